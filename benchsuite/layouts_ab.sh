#!/bin/bash
# Alternated before/after of two gtubes binaries (/tmp/g_base, /tmp/g_final) on both layouts,
# the peers' 1M scenes, fitted and near views, 3 rounds; rows: round scene view binary layout cpu_s frame_s hits B/link load
for r in 1 2 3; do for sc in neuron stream-var; do for v in fitted near; do
 E=""; if [ $v = near ]; then if [ $sc = neuron ]; then E="--camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40"; else E="--camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40"; fi; fi
 runs="g_base:f32 g_final:f32 g_base:compact g_final:compact"; [ $((r%2)) = 0 ] && runs="g_final:compact g_base:compact g_final:f32 g_base:f32"
 for x in $runs; do b=${x%%:*}; L=${x##*:}; l=$(cut -d' ' -f1 /proc/loadavg)
  /tmp/$b bench /tmp/scenes/${sc}_1m.tubes --layout $L --size 1024x1024 --threads 2 --frames 5 --json $E 2>/dev/null | python3 -c "import json,sys; d=json.load(sys.stdin); print($r,'$sc','$v','$b','$L',d['cpu_s'],d['frame_s'],d['hits'],d['bytes_per_link'],$l)"
 done; done; done; done
