#!/usr/bin/env bash
# Campaign throughput on 1 and 2 MPI ranks against one process with 1 and 2
# OpenMP threads, on the same campaign (a tethersim built with
# -DTETHERSIM_MPI=ON). Medians of REPEATS runs of each, in one invocation so
# the ratios share the machine's load:
#   scripts/bench_mpi.sh [TETHERSIM] [SAMPLES] [REPEATS]
# samples/s is the sweep's own (from the campaign's start to its file
# written); "process s" adds mpirun's start-up.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="$(realpath "${1:-$root/build-mpi/tethersim}")"
samples="${2:-16}" repeats="${3:-3}"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
# cases/mc_robustness.toml (both models, sampled control at 200 Hz, sensor
# noise) cut to 5 s of simulated time, as BM_Sweep does.
campaign="$work/mc_robustness_5s.toml"
sed -e "s|^case = \"paper_closed_loop.toml\"|case = \"$root/cases/paper_closed_loop.toml\"|" \
    -e 's|"simulation.t_end=30"|"simulation.t_end=5"|' "$root/cases/mc_robustness.toml" > "$campaign"
grep -q 'simulation.t_end=5' "$campaign" || { echo "bench_mpi: cannot cut cases/mc_robustness.toml to 5 s" >&2; exit 1; }
run() {  # LABEL THREADS [LAUNCHER...]: one timed sweep
  local label="$1" threads="$2"; shift 2
  local t0 t1
  t0=$(date +%s.%N)
  "$@" "$bin" sweep "$campaign" --samples "$samples" --threads "$threads" -o "$work/out.h5" --quiet --json \
    > "$work/j.json"
  t1=$(date +%s.%N)
  /usr/bin/python3 -c "import json,sys; j=json.load(open(sys.argv[1])); print(sys.argv[2], j['samples_per_s'], float(sys.argv[4]) - float(sys.argv[3]))" \
    "$work/j.json" "$label" "$t0" "$t1" >> "$work/times.txt"
}
# Round robin, so a drift in the machine's load touches every configuration.
for r in $(seq "$repeats"); do
  run "1 process x 1 thread" 1
  run "1 process x 2 threads" 2
  run "mpirun -np 1 x 1 thread" 1 mpirun -np 1
  run "mpirun -np 2 x 1 thread" 1 mpirun -np 2
done
/usr/bin/python3 - "$work/times.txt" "$samples" <<'PY'
import collections, statistics, sys
rows = collections.OrderedDict()
for line in open(sys.argv[1]):
    *label, rate, wall = line.split()
    rows.setdefault(" ".join(label), []).append((float(rate), float(wall)))
base = statistics.median(r for r, _ in rows["1 process x 1 thread"])
print(f"campaign: cases/mc_robustness.toml cut to 5 s, {sys.argv[2]} samples x 2 models; medians of {len(next(iter(rows.values())))}")
print(f"| {'configuration':<26} | samples/s | vs 1 thread | process s |")
print(f"|{'-' * 28}|-----------|-------------|-----------|")
for k, v in rows.items():
    rate = statistics.median(r for r, _ in v)
    wall = statistics.median(w for _, w in v)
    print(f"| {k:<26} | {rate:9.3f} | {rate / base:10.2f}x | {wall:9.2f} |")
PY
