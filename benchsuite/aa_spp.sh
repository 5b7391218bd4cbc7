#!/bin/bash
# alternate before/after: render --spp 1 and --spp 17, CPU s (user+sys) from /usr/bin/time
# usage: benchsuite/aa_spp.sh ROUNDS AFTER_BIN (the before binary: /tmp/aa16_before)  -> lines: round prog scene view spp cpu wall
R=${1:-3}; A=${2:-target/release/gtubes}
declare -A V
V[neuron,fitted]=""; V[neuron,near]="--camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40"
V[stream-var,fitted]=""; V[stream-var,near]="--camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40"
for r in $(seq 1 $R); do
 for sc in neuron stream-var; do for view in fitted near; do
  for b in /tmp/aa16_before $A; do
   name=$([ $b = /tmp/aa16_before ] && echo before || echo after)
   for spp in 1 17; do
    /usr/bin/time -f "$r $name $sc $view $spp %U %S %e" $b render /tmp/scenes/${sc}_1m.tubes -o /tmp/aa16_${name}_${sc}_${view}_$spp.png --depth /tmp/aa16_${name}_${sc}_${view}_$spp.depth.npy --size 1024x1024 --threads 2 --spp $spp ${V[$sc,$view]} 2>&1 >/dev/null | tail -1
   done
  done
 done; done
 uptime
done
