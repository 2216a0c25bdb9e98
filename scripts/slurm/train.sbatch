#!/bin/bash
# Data-parallel `pairdepth train` on a SLURM cluster: one rank per node, each with all of its
# node's cores. Edit the #SBATCH lines and the variables below, then: sbatch scripts/slurm/train.sbatch
# The dataset and OUT must be on a filesystem every node sees (rank 0 writes OUT; a rerun
# with RESUME=1 reads its checkpoint on every rank). docs/scaling.md explains the figures.
#SBATCH --job-name=pairdepth-train
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=16
#SBATCH --time=04:00:00
#SBATCH --output=pairdepth-train-%j.log
set -euo pipefail

DATASET=${DATASET:-/shared/pairdepth/dataset}
OUT=${OUT:-/shared/pairdepth/model}
PAIRDEPTH=${PAIRDEPTH:-pairdepth}
# The global batch (split evenly over the ranks) and the steps: with the batch and steps of a
# one-machine run the result is that run's, sooner (docs/scaling.md).
BATCH=${BATCH:-32}
STEPS=${STEPS:-4000}
RESUME=${RESUME:-0}  # 1: continue the run a failed job left in $OUT.partial

export MASTER_ADDR=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)
export MASTER_PORT=${MASTER_PORT:-29500}
export WORLD_SIZE=$SLURM_NTASKS
EXTRA=()
[ "$RESUME" = 1 ] && EXTRA+=(--resume)

# srun starts one task per node; each takes its rank from SLURM.
srun --kill-on-bad-exit=1 bash -c 'RANK=$SLURM_PROCID LOCAL_RANK=$SLURM_LOCALID exec "$0" --threads "$SLURM_CPUS_PER_TASK" train \
  --dataset "$1" --out "$2" --batch "$3" --steps "$4" "${@:5}"' \
  "$PAIRDEPTH" "$DATASET" "$OUT" "$BATCH" "$STEPS" "${EXTRA[@]}"
