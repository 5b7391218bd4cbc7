#!/bin/bash
# Session 10 (issue #16, compact leaf decode): the before/after rounds of docs/benchmarks.md.
# BEFORE: release build of afdb330; AFTER: this branch. Rows: 2026-12-21-compact11-ab.jsonl.
# 1M: for each round, scene and view: f32 (AFTER), compact BEFORE, compact AFTER [, AFTER with
# GTUBES_C11_PREFETCH=1, a measurement-only switch since removed].
#   gtubes bench /tmp/scenes/{neuron,stream-var}_1m.tubes --layout f32|compact --size 1024x1024 \
#     --threads 2 --json --frames 5 [near camera]
# 50M stream-var: gen.py stream-var --links 50000000; gtubes build IN -o X.gtscene --layout
# f32|compact --threads 2 (by BEFORE: the compact file format is unchanged), then for each round
# and view: gtubes bench X.gtscene --size 1024x1024 --threads 2 --json --frames 3 [near camera]
# Near cameras: neuron --camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40; stream-var
# --camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40.
