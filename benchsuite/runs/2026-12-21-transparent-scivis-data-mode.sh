#!/usr/bin/env bash
# Item 2: transparent scivis on the brain tractogram, 1024x1024, one thread per process.
# before = main's release build (per-pixel generator), after = this branch (per-surface).
set -u
BEFORE=/tmp/gtubes_before_tscivis
AFTER=/work/wt/tscivis/target/release/gtubes
IN=/work/shared/data/vtk/wma_brain_0001.vtk
ARGS="$IN --radius 0.4 --ao-samples 1 --opacity 0.3 --renderer scivis --size 1024x1024 --frames 1 --threads 1 --json"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_mpi_yield_when_idle=1
MPI="mpirun --oversubscribe --bind-to none"
for round in 1 2; do
  echo "{\"round\": $round, \"run\": \"before\", \"r\": $($BEFORE bench $ARGS | tail -1)}"
  echo "{\"round\": $round, \"run\": \"after\", \"r\": $($AFTER bench $ARGS | tail -1)}"
done
for round in 1; do
  for p in 2 3; do
    for mode in image data; do
      echo "{\"round\": $round, \"run\": \"$mode-$p\", \"r\": $($MPI -n $p $AFTER bench $ARGS --mpi-mode $mode | tail -1)}"
    done
  done
done
