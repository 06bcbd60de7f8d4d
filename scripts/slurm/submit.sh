#!/usr/bin/env bash
# Submits a campaign as a Slurm job array of K shards and a merge job that
# runs when every shard succeeded:
#   scripts/slurm/submit.sh CAMPAIGN.toml OUT.h5 K [CPUS_PER_TASK] [TETHERSIM]
# Prints the two job ids. Extra sbatch options go in SBATCH_OPTS (e.g. a partition).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
campaign="$(realpath "$1")"; out="$(realpath -m "$2")"; k="$3"; cpus="${4:-2}"
bin="${5:-$(command -v tethersim || true)}"
[[ -n "$bin" ]] || { echo "submit: no tethersim on PATH; give its path" >&2; exit 2; }
dir="${out%.h5}.shards"
array=$(sbatch --parsable ${SBATCH_OPTS:-} --array=0-$((k - 1)) --cpus-per-task="$cpus" \
        "$here/array.sbatch" "$campaign" "$dir" "$bin")
merge=$(sbatch --parsable ${SBATCH_OPTS:-} --dependency=afterok:"$array" "$here/merge.sbatch" "$dir" "$out" "$bin")
echo "array $array merge $merge"
