#!/bin/bash
# session 9: before (14fcdb1) vs after (main f69e467+), alternated, order flipped each round; CPU s per frame
N=/tmp/scenes/neuron_1m.tubes; S=/tmp/scenes/stream-var_1m.tubes
nn="--camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40"; sn="--camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40"
A=/tmp/g_before; B=/work/main/target/release/gtubes
for r in 1 2 3; do
 if [ $((r%2)) = 1 ]; then bins="$A $B"; else bins="$B $A"; fi
 for cfg in "neuron fitted raycast|$N|" "neuron near raycast|$N|$nn" "stream-var fitted raycast|$S|" "stream-var near raycast|$S|$sn" "neuron fitted scivis|$N|--renderer scivis" "neuron near scivis|$N|--renderer scivis $nn" "stream-var fitted scivis|$S|--renderer scivis" "stream-var near scivis|$S|--renderer scivis $sn"; do
  IFS='|' read name f extra <<< "$cfg"
  for b in $bins; do
   c=$($b bench $f --size 1024x1024 --threads 2 --frames 3 --json $extra 2>/dev/null | python3 -c "import sys,json; d=json.load(sys.stdin); print(round(d['cpu_s'],3), round(d['frame_s'],3))")
   echo "$r|$name|$( [ $b = $A ] && echo before || echo after)|$c"
  done
 done
done
