#!/usr/bin/env bash
# Builds the libFuzzer targets with clang-14 (ASan + UBSan): the case and
# --set parsers, the campaign parser, the checkpoint journal's reader and
# the merge of edited shards; fuzzes each for a quarter of FUZZ_SECONDS
# (default 60) from its seed corpus. New inputs go to a scratch directory; a
# crashing input is kept in $build/artifacts and fails the run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${TETHERSIM_FUZZ_BUILD_DIR:-$root/build-fuzz}"
TETHERSIM_SANITIZE_DEPS=1 "$root/scripts/install-deps.sh"
# -O1 like the fuzz targets: the library is built for coverage here, not speed.
CC=clang-14 CXX=clang++-14 cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DTETHERSIM_FUZZ=ON \
      -DCMAKE_CXX_FLAGS_RELEASE="-O1 -DNDEBUG" -DCMAKE_C_FLAGS_RELEASE="-O1 -DNDEBUG" \
      -DTETHERSIM_BUILD_TESTS=OFF -DTETHERSIM_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j "$(nproc)" --target case_parser_fuzz campaign_parser_fuzz checkpoint_fuzz shard_fuzz
scratch="$(mktemp -d)"; trap 'rm -rf "$scratch"' EXIT
mkdir -p "$build/artifacts" "$scratch/case" "$scratch/campaign" "$scratch/checkpoint" "$scratch/shard" \
         "$scratch/checkpoint_seeds" "$scratch/shard_seeds"
# Seed checkpoints from the project's own encoder; seed shard edits: one
# outcome, one status, one index, one range attribute (16 bytes each).
TETHERSIM_FUZZ_SEEDS="$scratch/checkpoint_seeds" "$build/checkpoint_fuzz"
edit() { /usr/bin/python3 -c "import struct,sys; sys.stdout.buffer.write(struct.pack('<BB6xq', $1, $2, $3))"; }
edit 3 1 100000000 > "$scratch/shard_seeds/outcome"
edit 2 2 77 > "$scratch/shard_seeds/status"
edit 0 3 -1 > "$scratch/shard_seeds/index"
edit 9 0 3 > "$scratch/shard_seeds/range"
# The time is shared: a quarter to each parser.
part=$(( (${FUZZ_SECONDS:-60} + 3) / 4 ))
run() {
  local target=$1; shift
  "$build/$target" -max_total_time="$part" -print_final_stats=1 -artifact_prefix="$build/artifacts/" "$@"
}
run case_parser_fuzz "$scratch/case" "$root/tests/fuzz/corpus"
run campaign_parser_fuzz "$scratch/campaign" "$root/tests/fuzz/campaign_corpus"
run checkpoint_fuzz "$scratch/checkpoint" "$scratch/checkpoint_seeds"
run shard_fuzz -max_len=1024 "$scratch/shard" "$scratch/shard_seeds"
echo "fuzz: no crash in ${FUZZ_SECONDS:-60} s"
