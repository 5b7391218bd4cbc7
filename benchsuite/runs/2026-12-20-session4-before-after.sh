#!/bin/bash
# before = release build of 13c5aad (session start), after = 3c9fd3c; output: case binary cpu_s_per_frame frame_s (wall), 1024x1024, 2 threads, peers preset fitted view unless a camera is given; scenes from shared/peers/gen.py neuron|stream-var --links 1000000
# alternated before/after; prints case, binary, cpu_s per frame, frame_s
N=/tmp/scenes/neuron_1m.tubes; S=/tmp/scenes/stream-var_1m.tubes
cases=(
"neuron-fit-raycast|$N --frames 5"
"neuron-near-raycast|$N --frames 5 --camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40"
"neuron-fit-scivis|$N --frames 2 --renderer scivis"
"stream-fit-raycast|$S --frames 5"
"stream-near-raycast|$S --frames 5 --camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40"
"stream-near-scivis|$S --frames 2 --renderer scivis --camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40"
)
for r in 1 2 3; do for c in "${cases[@]}"; do name=${c%%|*}; args=${c#*|}
 for b in before after; do
  /tmp/gt_$b bench $args --size 1024x1024 --threads 2 --json 2>/dev/null | python3 -c "import json,sys; d=json.load(sys.stdin); print('$name $b %.4f %.4f' % (d['cpu_s'], d['frame_s']))"
 done; done; done
