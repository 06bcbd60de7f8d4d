#!/usr/bin/env bash
# Builds the libFuzzer target on the case and --set parsers with clang-14
# (ASan + UBSan) and fuzzes for FUZZ_SECONDS (default 60) from the seed
# corpus in tests/fuzz/corpus. New inputs go to a scratch directory; a
# crashing input is kept in $build/artifacts and fails the run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${TETHERSIM_FUZZ_BUILD_DIR:-$root/build-fuzz}"
TETHERSIM_SANITIZE_DEPS=1 "$root/scripts/install-deps.sh"
CC=clang-14 CXX=clang++-14 cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DTETHERSIM_FUZZ=ON \
      -DTETHERSIM_BUILD_TESTS=OFF -DTETHERSIM_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j "$(nproc)" --target case_parser_fuzz campaign_parser_fuzz
scratch="$(mktemp -d)"; trap 'rm -rf "$scratch"' EXIT
mkdir -p "$build/artifacts" "$scratch/case" "$scratch/campaign"
# The time is shared: half to the case parser, half to the campaign parser.
half=$(( (${FUZZ_SECONDS:-60} + 1) / 2 ))
"$build/case_parser_fuzz" -max_total_time="$half" -print_final_stats=1 \
  -artifact_prefix="$build/artifacts/" "$scratch/case" "$root/tests/fuzz/corpus"
"$build/campaign_parser_fuzz" -max_total_time="$half" -print_final_stats=1 \
  -artifact_prefix="$build/artifacts/" "$scratch/campaign" "$root/tests/fuzz/campaign_corpus"
echo "fuzz: no crash in ${FUZZ_SECONDS:-60} s"
