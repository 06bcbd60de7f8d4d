#!/usr/bin/python3
"""Compares two benchmark JSON files (scripts/bench.sh) benchmark by benchmark.

    /usr/bin/python3 scripts/bench_compare.py OLD.json NEW.json [--threshold 0.10] [--alpha 0.05]

For every benchmark in both files: the ratio of the median real times
(new / old) and a one-sided Mann-Whitney U test over the repetitions (exact
for up to 12 + 12 repetitions, normal approximation above). A benchmark is a
significant slowdown when its ratio exceeds 1 + threshold and the test's
p-value is below alpha; then the exit code is 1.
"""
import argparse
import itertools
import json
import math
import sys
from collections import defaultdict


def load(path):
    try:
        d = json.load(open(path))
    except (OSError, ValueError) as e:
        sys.exit(f"bench_compare: cannot read {path}: {e}")
    times = defaultdict(list)
    for b in d.get("benchmarks", []):
        if b.get("run_type", "iteration") != "iteration":
            continue
        name = b.get("run_name", b["name"])
        times[name].append(float(b["real_time"]))
    return times


def median(v):
    s = sorted(v)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def u_statistic(x, y):
    """U of y over x: pairs (xi, yj) with yj > xi, ties counting one half."""
    return sum(1.0 if b > a else 0.5 if b == a else 0.0 for a in x for b in y)


def p_slower(old, new):
    """One-sided p-value of H1: new is stochastically larger than old."""
    u = u_statistic(old, new)
    n1, n2 = len(old), len(new)
    if n1 + n2 <= 24:
        pooled = old + new
        count = total = 0
        for idx in itertools.combinations(range(n1 + n2), n2):
            chosen = set(idx)
            y = [pooled[i] for i in idx]
            x = [pooled[i] for i in range(n1 + n2) if i not in chosen]
            total += 1
            count += u_statistic(x, y) >= u - 1e-12
        return count / total
    mu = n1 * n2 / 2.0
    sigma = math.sqrt(n1 * n2 * (n1 + n2 + 1) / 12.0)
    z = (u - mu - 0.5) / sigma
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--threshold", type=float, default=0.10, help="slowdown that counts (default 0.10 = 10 %%)")
    ap.add_argument("--alpha", type=float, default=0.05, help="significance level (default 0.05)")
    a = ap.parse_args()
    old, new = load(a.old), load(a.new)
    common = sorted(set(old) & set(new))
    if not common:
        sys.exit("bench_compare: no benchmark in both files")
    slow = []
    print(f"{'benchmark':48s} {'old median':>12s} {'new median':>12s} {'ratio':>7s} {'p(slower)':>10s}  verdict")
    for name in common:
        mo, mn = median(old[name]), median(new[name])
        ratio = mn / mo if mo > 0 else float("inf")
        p = p_slower(old[name], new[name])
        verdict = "ok"
        if ratio > 1.0 + a.threshold and p < a.alpha:
            verdict = "SLOWER"
            slow.append(name)
        elif ratio < 1.0 - a.threshold and p_slower(new[name], old[name]) < a.alpha:
            verdict = "faster"
        print(f"{name:48s} {mo:12.4g} {mn:12.4g} {ratio:7.3f} {p:10.4f}  {verdict}")
    for name in sorted(set(old) ^ set(new)):
        print(f"{name:48s} only in {'old' if name in old else 'new'}")
    if slow:
        print(f"bench_compare: {len(slow)} significant slowdown(s) past {100 * a.threshold:.0f} %: {', '.join(slow)}")
        return 1
    print("bench_compare: no significant slowdown")
    return 0


if __name__ == "__main__":
    sys.exit(main())
