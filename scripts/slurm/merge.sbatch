#!/usr/bin/env bash
# Joins the shards of array.sbatch into one campaign file, after the array:
#   sbatch --dependency=afterok:ARRAY_JOB merge.sbatch SHARD_DIR OUT.h5 [TETHERSIM]
#SBATCH --job-name=tethersim-merge
#SBATCH --output=%x-%j.log
set -euo pipefail
dir="$1"; out="$2"; bin="${3:-tethersim}"
shopt -s nullglob
shards=("$dir"/shard-*.h5)
(( ${#shards[@]} > 0 )) || { echo "merge: no shards in $dir" >&2; exit 2; }
exec "$bin" merge "${shards[@]}" -o "$out"
