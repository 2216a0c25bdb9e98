#!/bin/bash
# A sharded `pairdepth build-dataset` as a SLURM job array, then the merge once every shard
# is done. PAIRS is a text file with one take per line: "LQ HQ ALIGNMENT" (paths every
# node sees). Edit the array size (the shard count) and the variables, then:
#   sbatch scripts/slurm/build-dataset.sbatch
# It submits the merge itself (a job that waits for the whole array).
#SBATCH --job-name=pairdepth-dataset
#SBATCH --array=0-7
#SBATCH --cpus-per-task=8
#SBATCH --time=02:00:00
#SBATCH --output=pairdepth-dataset-%A_%a.log
set -euo pipefail

PAIRS=${PAIRS:-/shared/pairdepth/pairs.txt}
OUT=${OUT:-/shared/pairdepth/dataset}
PAIRDEPTH=${PAIRDEPTH:-pairdepth}
SHARDS=$SLURM_ARRAY_TASK_COUNT
K=$SLURM_ARRAY_TASK_ID

ARGS=()
while read -r lq hq alignment; do
  [ -n "$lq" ] && ARGS+=(--pair "$lq" "$hq" "$alignment")
done <"$PAIRS"

"$PAIRDEPTH" --threads "$SLURM_CPUS_PER_TASK" build-dataset "${ARGS[@]}" --shard "$K/$SHARDS" \
  --out "$OUT.shard$K"

if [ "$K" = 0 ]; then
  SHARD_DIRS=()
  for ((k = 0; k < SHARDS; k++)); do SHARD_DIRS+=("$OUT.shard$k"); done
  sbatch --dependency="afterok:$SLURM_ARRAY_JOB_ID" --job-name=pairdepth-merge \
    --wrap="$PAIRDEPTH dataset merge ${SHARD_DIRS[*]} --out $OUT"
fi
