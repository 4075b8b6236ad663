#!/bin/bash
# Joins the N parts of eval.sbatch, OUT/shard-1 .. OUT/shard-N, into OUT/all: the tables and
# plots of the whole run (`reorient eval --merge`, which runs nothing and refuses a missing,
# doubled or unfinished part). Submit it after the array, with afterok (see eval.sbatch).
# Arguments after OUT go to `reorient eval --merge`, e.g. `--budget-ms 2500` to judge the run
# by another budget than the default.
#SBATCH --job-name=reorient-eval-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail
parts=${1:?the number of parts, then OUT}
out=${2:?the number of parts, then OUT}
shift 2
shards=$(seq -s, -f "$out/shard-%g" 1 "$parts")
"${REORIENT:-reorient}" eval --merge "$shards" --out "$out/all" "$@"
