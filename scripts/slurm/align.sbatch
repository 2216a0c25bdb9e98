#!/bin/bash
# A sharded `pairdepth align --shard K/N` as a SLURM job array: every take of the list aligned
# on its own, shard K the takes k with k % N == K, all into one OUT folder
# (OUT/<take>/alignment.json). PAIRS is a text file with one take per line: "LQ HQ" (paths
# every node sees). Edit the array size (the shard count) and the variables, then:
#   sbatch scripts/slurm/align.sbatch
# A take that is refused is named in its task's log (the task fails, its other takes are
# written); rerunning a task refuses the takes it has written (EXTRA=--force replaces them).
# For one rig over many takes, EXTRINSIC=rig.json solves each take's clock offset alone.
#SBATCH --job-name=pairdepth-align
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --output=pairdepth-align-%A_%a.log
set -euo pipefail

PAIRS=${PAIRS:-/shared/pairdepth/takes.txt}
OUT=${OUT:-/shared/pairdepth/aligned}
PAIRDEPTH=${PAIRDEPTH:-pairdepth}
EXTRINSIC=${EXTRINSIC:-}
SHARDS=$SLURM_ARRAY_TASK_COUNT
K=$SLURM_ARRAY_TASK_ID

ARGS=()
while read -r lq hq; do
  [ -n "$lq" ] && ARGS+=(--pair "$lq" "$hq")
done <"$PAIRS"
[ -n "$EXTRINSIC" ] && ARGS+=(--extrinsic "$EXTRINSIC")
# shellcheck disable=SC2206
[ -n "${EXTRA:-}" ] && ARGS+=($EXTRA)

exec "$PAIRDEPTH" --threads "$SLURM_CPUS_PER_TASK" align "${ARGS[@]}" --out-dir "$OUT" \
  --shard "$K/$SHARDS"
