#!/usr/bin/env bash
# One shard of a tethersim campaign per array task:
#   sbatch --array=0-K --cpus-per-task=C array.sbatch CAMPAIGN.toml SHARD_DIR [TETHERSIM]
# Task i of K+1 runs samples [i*n/(K+1), (i+1)*n/(K+1)) with C OpenMP threads
# into SHARD_DIR/shard-i.h5 (a complete campaign file for its range, with
# SHARD_DIR/shard-i.h5.partial as its checkpoint; resubmitting the task resumes it).
#SBATCH --job-name=tethersim-shard
#SBATCH --output=%x-%A_%a.log
set -euo pipefail
campaign="$1"; dir="$2"; bin="${3:-tethersim}"
n="$("$bin" check "$campaign" --json 2>/dev/null | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["samples"])')"
tasks="${SLURM_ARRAY_TASK_COUNT:?run as a job array (sbatch --array=0-K)}"
i="${SLURM_ARRAY_TASK_ID}"
start=$(( i * n / tasks )); end=$(( (i + 1) * n / tasks ))
threads="${SLURM_CPUS_PER_TASK:-1}"
mkdir -p "$dir"
out="$dir/shard-$i.h5"
if [[ -f "$out" ]]; then echo "shard $i: $out is complete"; exit 0; fi
resume=(); [[ -f "$out.partial" ]] && resume=(--resume)
(( end > start )) || { echo "shard $i: no samples (more tasks than samples)"; exit 0; }
exec "$bin" sweep "$campaign" --range "$start:$end" -o "$out" --threads "$threads" "${resume[@]}"
