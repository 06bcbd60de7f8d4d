#!/usr/bin/env bash
# bench_compare.py on synthetic benchmark files: an equal pair passes, a pair
# 30 % slower on every repetition fails, a noisy pair whose medians differ by
# less than the threshold passes.
set -euo pipefail
root="$1"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
make_json() {  # file, then name:time pairs
  local f="$1"; shift
  /usr/bin/python3 - "$f" "$@" <<'PY'
import json, sys
out, pairs = sys.argv[1], sys.argv[2:]
b = []
for p in pairs:
    name, t = p.split(":")
    b.append({"name": name, "run_name": name, "run_type": "iteration", "real_time": float(t), "time_unit": "ms"})
json.dump({"benchmarks": b}, open(out, "w"))
PY
}
make_json "$work/old.json" A:10 A:10.2 A:9.9 A:10.1 A:10 B:5 B:5.1 B:4.9 B:5 B:5
make_json "$work/same.json" A:10.1 A:9.9 A:10 A:10.2 A:10 B:5 B:4.9 B:5.1 B:5 B:5.05
make_json "$work/slow.json" A:13 A:13.2 A:12.9 A:13.1 A:13 B:5 B:5.1 B:4.9 B:5 B:5
make_json "$work/noisy.json" A:9 A:11.5 A:10.4 A:8.8 A:10.6 B:5 B:5.1 B:4.9 B:5 B:5
/usr/bin/python3 "$root/scripts/bench_compare.py" "$work/old.json" "$work/same.json" >/dev/null
if /usr/bin/python3 "$root/scripts/bench_compare.py" "$work/old.json" "$work/slow.json" > "$work/out"; then
  echo "a 30 % slowdown passed"; exit 1
fi
grep -q "A .*SLOWER" "$work/out" || { echo "A not flagged"; cat "$work/out"; exit 1; }
grep -q "^B .* ok" "$work/out" || { echo "B flagged"; cat "$work/out"; exit 1; }
/usr/bin/python3 "$root/scripts/bench_compare.py" "$work/old.json" "$work/noisy.json" >/dev/null
echo "bench_compare_test: ok"
