#!/usr/bin/env bash
# usage: BEFORE=.. AFTER=.. BUNDLE=.. NEURON=.. STREAMVAR=.. 2026-12-21-transparency-sweep.sh ROUNDS OUT.jsonl [regex]
# Alternates before/after/csg/opaque per scene; summary: 2026-12-21-transparency-sweep-summary.py OUT.jsonl
set -u
ROUNDS=$1; OUT=$2; FILTER=${3:-.}
# BEFORE and AFTER: the two gtubes binaries; BUNDLE: `gtubes generate bundle --lines 20000 --steps 50 --radius 0.1 -o bundle.tubes`;
# NEURON, STREAMVAR: gen.py neuron / stream-var --links 1000000 as .tubes.
B=${BEFORE:?}; A=${AFTER:?}
BRAIN=${BRAIN:-/work/shared/data/vtk/wma_brain_0001.vtk}
NEAR="--camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40"
# name|scene args|which runs (b=before exact, a=after exact, c=csg(after), o=opaque(after))
CONFIGS=(
"brain-raycast-0.3|$BRAIN --radius 0.4 --opacity 0.3|bac"
"brain-raycast-opaque|$BRAIN --radius 0.4|o"
"brain-scivis-0.3|$BRAIN --radius 0.4 --renderer scivis --ao-samples 1 --opacity 0.3|bac"
"brain-scivis-opaque|$BRAIN --radius 0.4 --renderer scivis --ao-samples 1|o"
"neuron-near-0.3|$NEURON $NEAR --opacity 0.3|bac"
"neuron-near-opaque|$NEURON $NEAR|o"
"streamvar-fit-0.3|$STREAMVAR --opacity 0.3|bac"
"bundle-0.1|$BUNDLE --opacity 0.1|bac"
"bundle-0.3|$BUNDLE --opacity 0.3|bac"
"bundle-0.5|$BUNDLE --opacity 0.5|bac"
"bundle-opaque|$BUNDLE --transparency exact|bac"
"bundle-off|$BUNDLE|o"
)
for r in $(seq 1 "$ROUNDS"); do
  for c in "${CONFIGS[@]}"; do
    IFS='|' read -r name args runs <<<"$c"
    echo "$name" | grep -qE "$FILTER" || continue
    for k in $(echo "$runs" | fold -w1); do
      case $k in
        b) bin=$B; extra=""; prog=before;;
        a) bin=$A; extra=""; prog=after;;
        c) bin=$A; extra="--transparency csg"; prog=csg; args=${args/--transparency exact/};;
        o) bin=$A; extra=""; prog=opaque;;
      esac
      load=$(cut -d' ' -f1 /proc/loadavg)
      j=$($bin bench $args $extra --size 1024x1024 --threads 2 --frames 3 --json 2>/dev/null | tail -1)
      cpu=$(echo "$j" | python3 -c 'import json,sys; print(json.load(sys.stdin)["cpu_s"])' 2>/dev/null)
      echo "{\"round\":$r,\"config\":\"$name\",\"program\":\"$prog\",\"load\":$load,\"cpu_s\":${cpu:-null},\"args\":\"$args $extra\"}" | tee -a "$OUT"
    done
  done
done
