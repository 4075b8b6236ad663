#!/bin/bash
# An evaluation in N parts, one per array task, each into OUT/shard-I on storage every node
# mounts; eval-merge.sbatch joins them once all have succeeded:
#
#   job=$(sbatch --parsable --array=1-8 deploy/slurm/eval.sbatch 8 runs/eval --tasks 120 --seeds 3)
#   sbatch --dependency=afterok:"$job" --kill-on-invalid-dep=yes deploy/slurm/eval-merge.sbatch 8 runs/eval
#
# The first two arguments are the number of parts and OUT; the rest are `reorient eval`'s, to
# which each task adds its --shard I/N, --threads and --out. A part resumes from its
# episodes.jsonl: resubmitting the array, or only a failed task (--array=3), then the merge,
# finishes the run. The binary is $REORIENT, or `reorient` on the PATH.
#SBATCH --job-name=reorient-eval
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail
parts=${1:?the number of parts, OUT, then the arguments of reorient eval}
out=${2:?the number of parts, OUT, then the arguments of reorient eval}
shift 2
part="$SLURM_ARRAY_TASK_ID/$parts"
"${REORIENT:-reorient}" eval "$@" --shard "$part" --threads "$SLURM_CPUS_PER_TASK" \
  --out "$out/shard-$SLURM_ARRAY_TASK_ID" || {
  status=$?
  echo "reorient-eval: array task $SLURM_ARRAY_TASK_ID (part $part) failed with status $status;" \
    "resubmit it (--array=$SLURM_ARRAY_TASK_ID), then the merge, to resume" >&2
  exit "$status"
}
