#!/bin/bash
# Build time, peak RSS and trace CPU per frame of two gtubes binaries and Embree 3, alternated
# (issue #15): BEFORE=/tmp/fb_before AFTER=/tmp/fb_after EMBREE=/tmp/gtubes-peers/embree_bench
#   benchsuite/build_vs_embree.sh ROUNDS OUT.jsonl   (scenes in /tmp/scenes/{neuron,stream-var}_1m.tubes)
R=${1:-3}
OUT=${2:-/tmp/build_vs_embree.jsonl}
BEFORE=${BEFORE:-/tmp/fb_before}; AFTER=${AFTER:-/tmp/fb_after}; EMBREE=${EMBREE:-/tmp/gtubes-peers/embree_bench}
for r in $(seq 1 $R); do
 for sc in neuron stream-var; do
  f=/tmp/scenes/${sc}_1m.tubes
  if [ $sc = neuron ]; then NEAR="--camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40"; ENEAR="--eye 0,0.3,6 --target 0,0.3,0 --fov 40";
  else NEAR="--camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40"; ENEAR="--eye 0,0,1.6 --target 0,0,0 --fov 40"; fi
  for view in fitted near; do
   if [ $view = fitted ]; then V=""; EV=""; else V="$NEAR"; EV="$ENEAR"; fi
   if [ $((r % 2)) = 1 ]; then order="before after"; else order="after before"; fi
   for b in $order; do
     echo "{\"round\":$r,\"bin\":\"$b\",\"scene\":\"$sc\",\"view\":\"$view\",\"load\":\"$(cut -d' ' -f1 /proc/loadavg)\",\"r\":$($([ $b = before ] && echo $BEFORE || echo $AFTER) bench $f --size 1024x1024 --frames 5 --threads 2 --json $V 2>/dev/null | tail -1)}" >> $OUT
   done
   if [ $view = fitted ]; then
     echo "{\"round\":$r,\"bin\":\"embree\",\"scene\":\"$sc\",\"view\":\"$view\",\"load\":\"$(cut -d' ' -f1 /proc/loadavg)\",\"r\":$($EMBREE $f -w 1024 -H 1024 --frames 5 --threads 2 --packet 8 $EV --out /tmp/build_vs_embree_img | grep '^JSON' | sed 's/^JSON //')}" >> $OUT
   fi
  done
 done
done
