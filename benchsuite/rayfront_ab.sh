#!/bin/bash
# usage: rf_ab.sh ROUNDS BIN... ; prints scene view bin cpu_s frame_s hits load
R=$1; shift
for r in $(seq $R); do
 for sc in neuron stream-var; do
  for v in fitted near; do
   extra=""
   if [ $v = near ]; then if [ $sc = neuron ]; then extra="--camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40"; else extra="--camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40"; fi; fi
   bins=("$@"); if [ $((r % 2)) = 0 ]; then bins=($(printf '%s\n' "$@" | tac)); fi
   for b in "${bins[@]}"; do
     l=$(cut -d' ' -f1 /proc/loadavg)
     j=$($b bench /tmp/scenes/${sc}_1m.tubes --size 1024x1024 --threads 2 --frames 5 --json $extra 2>/dev/null)
     python3 -c "import json,sys; d=json.loads(sys.argv[1]); print(sys.argv[2],sys.argv[3],sys.argv[4],sys.argv[5],d['cpu_s'],d['frame_s'],d['hits'],sys.argv[6])" "$j" $r $sc $v $(basename $b) $l
   done
  done
 done
done
