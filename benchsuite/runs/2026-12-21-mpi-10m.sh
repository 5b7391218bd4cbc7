#!/usr/bin/env bash
set -u
cd /work/wt/tscivis
S=/tmp/gtubes-scenes
echo "== strong f32, opacity 1"; python3 benchsuite/mpi.py --scene $S/n10m.gtscene --modes image,data,data-gather --opacities 1 --rounds 1 --frames 1 --size 512
echo "== strong f32, opacity 0.3"; python3 benchsuite/mpi.py --scene $S/n10m.gtscene --modes data --opacities 0.3 --rounds 1 --frames 1 --size 512
echo "== weak f32"; python3 benchsuite/mpi.py --weak 10000000 --gtscene --modes data --opacities 1 --rounds 1 --frames 1 --size 512
echo "== strong compact"; python3 benchsuite/mpi.py --scene $S/n10m_compact.gtscene --modes data --opacities 1 --rounds 1 --frames 1 --size 512
