#!/bin/bash
# Instructions executed per layout in one frame of each of two prebuilt scenes (callgrind), the
# deterministic companion of frames_ab.sh: the CPU time of this shared machine swings by a few
# per cent from run to run, an instruction count does not. It is not the time (a cache miss
# costs no instruction, a register copy removed at rename costs one), so a change is kept on
# frames_ab.sh's figures; the counts show where the instructions went.
#
#   benchsuite/frames_ir.sh FRAMES_AB_BINARY F32.gtscene COMPACT.gtscene [fitted|near] [SCENE]
#
# FRAMES_AB_BINARY is a release build of `cargo build --release --example frames_ab`; SCENE is
# stream-var (default) or neuron and picks the views as frames_ab.sh does. Needs valgrind. Prints
# the inclusive instruction counts of each layout's `Traceable::closest_packets` (one frame of
# 1024² primary rays), of its packet leaves and of the f32 hit records (the compact ones are
# inlined into the walk's caller), and their ratio.
set -e
BIN=$1; F32=$2; CMP=$3; VIEW=${4:-near}; SCENE=${5:-stream-var}
[ -x "$BIN" ] && [ -f "$F32" ] && [ -f "$CMP" ] || {
  echo "usage: $0 FRAMES_AB_BINARY F32.gtscene COMPACT.gtscene [fitted|near] [stream-var|neuron]" >&2; exit 2; }
command -v valgrind >/dev/null || { echo "$0: needs valgrind (apt-get install valgrind)" >&2; exit 2; }
case $SCENE-$VIEW in
  stream-var-fitted) CAM="--camera-pos 0,0,5.081 --camera-target 0,0,0 --fovy 40" ;;
  stream-var-near) CAM="--camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40" ;;
  neuron-fitted) CAM="--camera-pos 0.06902647018432617,0.3872244358062744,27.061593829156138 --camera-target 0.06902647018432617,0.3872244358062744,-0.011817455291748047 --fovy 40" ;;
  neuron-near) CAM="--camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40" ;;
  *) echo "$0: view fitted or near, scene stream-var or neuron" >&2; exit 2 ;;
esac
OUT=${KEEP:-$(mktemp -d)}
[ -n "$KEEP" ] || trap 'rm -rf "$OUT"' EXIT
valgrind --tool=callgrind --toggle-collect='*Traceable>::closest_packets*' \
  --callgrind-out-file="$OUT/cg.out" "$BIN" "$F32" "$CMP" --pairs 1 $CAM >"$OUT/log" 2>&1 ||
  { tail -5 "$OUT/log" >&2; exit 1; }
callgrind_annotate --inclusive=yes --show=Ir "$OUT/cg.out" 2>/dev/null | python3 -c "
import re, sys
want = {
    'compact': r'<gtubes_scene::compact::CompactScene as gtubes_scene::traceable::Traceable>::closest_packets ',
    'f32': r'<gtubes_scene::Scene as gtubes_scene::traceable::Traceable>::closest_packets ',
    'compact leaves': r'gtubes_scene::compact::packet::leaf_packets ',
    'f32 leaves': r'gtubes_bvh::packet::leaf_packets ',
    'f32 hit records': r'gtubes_scene::Scene::hit_record ',
}
got = {}
for line in sys.stdin:
    m = re.match(r'\s*([\d,]+) ', line)
    if not m or '=>' in line:
        continue
    # Inlined parts of a function come as lines of their own source files: its own line, the
    # inclusive total, is the largest.
    for k, pat in want.items():
        if pat in line.rstrip() + ' ':
            got[k] = max(got.get(k, 0), int(m.group(1).replace(',', '')))
for k in want:
    print('%-16s %15s' % (k, format(got.get(k, 0), ',')))
if got.get('f32'):
    print('compact / f32    %15.3f' % (got.get('compact', 0) / got['f32']))
"
