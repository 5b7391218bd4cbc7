#!/bin/bash
# session 10: before (main afdb330) vs after (main at the session's end), alternated, order flipped each round; CPU s per frame
N=/tmp/scenes/neuron_1m.tubes; S=/tmp/scenes/stream-var_1m.tubes
BR=$(ls /work/shared/data/vtk/*wma_brain_0001*.vtk 2>/dev/null | head -1)
nn="--camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40"; sn="--camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40"
A=${A:-/tmp/g_s10_before}; B=${B:-/work/main/target/release/gtubes}
ROUNDS=${ROUNDS:-3}
for r in $(seq 1 $ROUNDS); do
 if [ $((r%2)) = 1 ]; then bins="$A $B"; else bins="$B $A"; fi
 for cfg in "neuron fitted raycast|$N|" "neuron near raycast|$N|$nn" "stream-var fitted raycast|$S|" "stream-var near raycast|$S|$sn" \
   "neuron fitted scivis|$N|--renderer scivis" "neuron near scivis|$N|--renderer scivis $nn" "stream-var fitted scivis|$S|--renderer scivis" "stream-var near scivis|$S|--renderer scivis $sn" \
   "neuron fitted compact|$N|--layout compact" "neuron near compact|$N|--layout compact $nn" "stream-var fitted compact|$S|--layout compact" "stream-var near compact|$S|--layout compact $sn" \
   "neuron near raycast a0.3|$N|--opacity 0.3 $nn" "stream-var fitted raycast a0.3|$S|--opacity 0.3" "brain raycast a0.3|$BR|--radius 0.4 --opacity 0.3" "brain scivis a0.3|$BR|--radius 0.4 --renderer scivis --ao-samples 1 --opacity 0.3" "brain scivis opaque|$BR|--radius 0.4 --renderer scivis --ao-samples 1"; do
  IFS='|' read name f extra <<< "$cfg"
  for b in $bins; do
   c=$($b bench $f --size 1024x1024 --threads 2 --frames 3 --json $extra 2>/dev/null | python3 -c "import sys,json; d=json.load(sys.stdin); print(round(d['cpu_s'],4), round(d['frame_s'],4))")
   echo "$r|$name|$( [ $b = $A ] && echo before || echo after)|$c"
  done
 done
done
# anti-aliasing: benchsuite/aa_spp.sh 2 AFTER_BINARY (its before binary is /tmp/aa16_before, a copy of afdb330)
