#!/bin/bash
# f32 against compact prebuilt scenes, frame by frame in one process (examples/frames_ab.rs),
# at the fitted and near views of the peers' scenes, as docs/benchmarks.md reports them.
#
#   benchsuite/frames_ab.sh PAIRS SCENE F32.gtscene LABEL=FRAMES_AB_BINARY:COMPACT.gtscene ...
#
# SCENE is neuron or stream-var (it picks the views: the fitted one `gtubes bench` makes for the
# peers' 1M and 50M scenes, and the issue's near view). Each LABEL's binary (a release build of
# `cargo build --release --example frames_ab`, e.g. of two commits) times its COMPACT file
# against F32 in one process; the lines give both medians and the quartiles of the per-pair
# ratios compact / f32. Alternate the labels over several calls.
set -e
P=$1; SCENE=$2; F32=$3; shift 3
case $SCENE in
  neuron) FIT="--camera-pos 0.06902647018432617,0.3872244358062744,27.061593829156138 --camera-target 0.06902647018432617,0.3872244358062744,-0.011817455291748047 --fovy 40"
          NEAR="--camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40" ;;
  stream-var) FIT="--camera-pos 0,0,5.081 --camera-target 0,0,0 --fovy 40"
          NEAR="--camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40" ;;
  *) echo "SCENE: neuron or stream-var" >&2; exit 2 ;;
esac
for view in fitted near; do
  V="$FIT"; [ $view = near ] && V="$NEAR"
  for spec in "$@"; do
    label=${spec%%=*}; rest=${spec#*=}; bin=${rest%%:*}; file=${rest#*:}
    $bin "$F32" "$file" --pairs "$P" $V | python3 -c "
import json, sys
x = json.load(sys.stdin)
print('$label $SCENE $view', 'f32 %.3f compact %.3f CPU s' % (x['cpu_a_median'], x['cpu_b_median']),
      'compact/f32 q1 %.3f median %.3f q3 %.3f' % (x['ratio_q1'], x['ratio_median'], x['ratio_q3']),
      'hits', x['hits'], 'load', open('/proc/loadavg').read().split()[0])"
  done
done
