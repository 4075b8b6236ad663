#!/bin/bash
# A data set generated in N parts, one per array task, into one directory every node mounts
# (a shard is written under a temporary name and renamed into place, the index under a lock):
#
#   sbatch --array=1-8 deploy/slurm/datagen.sbatch 8 --scenes 2560 --out data/
#
# The first argument is the number of parts; the rest are `reorient datagen`'s, to which each
# task adds its --shard I/N and --threads. Finished shards are kept: resubmitting the array, or
# only a failed task (--array=3), resumes. The binary is $REORIENT, or `reorient` on the PATH.
#SBATCH --job-name=reorient-datagen
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail
parts=${1:?the number of parts first, then the arguments of reorient datagen}
shift
part="$SLURM_ARRAY_TASK_ID/$parts"
"${REORIENT:-reorient}" datagen "$@" --shard "$part" --threads "$SLURM_CPUS_PER_TASK" || {
  status=$?
  echo "reorient-datagen: array task $SLURM_ARRAY_TASK_ID (part $part) failed with status $status;" \
    "resubmit it (--array=$SLURM_ARRAY_TASK_ID) to resume" >&2
  exit "$status"
}
