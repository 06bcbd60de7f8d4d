#!/usr/bin/env bash
# Runs the benchmark suite with repetitions and writes Google Benchmark JSON
# stamped with the machine, compiler, SUNDIALS version and commit.
#   scripts/bench.sh [OUT.json] [extra tethersim_bench flags...]
# REPS (default 5) sets the repetitions; medians are what to quote.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${TETHERSIM_BUILD_DIR:-$root/build}"
out="${1:-$root/bench/results-$(date -u +%Y%m%dT%H%M%SZ).json}"
shift || true
"$root/scripts/build.sh" >/dev/null
raw="$(mktemp)"; trap 'rm -f "$raw"' EXIT
"$build/bench/tethersim_bench" --benchmark_repetitions="${REPS:-5}" --benchmark_out="$raw" \
  --benchmark_out_format=json "$@" >&2
commit="$(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)"
if [[ -n "$(git -C "$root" status --porcelain 2>/dev/null)" ]]; then commit="$commit-dirty"; fi
/usr/bin/python3 - "$raw" "$out" "$commit" <<'PY'
import json, platform, subprocess, sys
raw, out, commit = sys.argv[1:4]
d = json.load(open(raw))
def cmd(*a):
    try:
        return subprocess.run(a, capture_output=True, text=True).stdout.strip()
    except OSError:
        return "unknown"
cpu = "unknown"
for line in open("/proc/cpuinfo"):
    if line.startswith("model name"):
        cpu = line.split(":", 1)[1].strip()
        break
d["tethersim_context"] = {
    "commit": commit,
    "machine": platform.node(),
    "cpu": cpu,
    "cores": d.get("context", {}).get("num_cpus"),
    "kernel": platform.release(),
    "compiler": cmd("c++", "--version").splitlines()[0] if cmd("c++", "--version") else "unknown",
    "sundials": cmd("dpkg-query", "-W", "-f=${Version}", "libsundials-dev"),
}
json.dump(d, open(out, "w"), indent=1)
print(f"bench: wrote {out}")
PY
