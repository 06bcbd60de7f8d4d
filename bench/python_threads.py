#!/usr/bin/python3
"""Python thread pool of runs: the module releases the GIL while a run
integrates, so 2 threads run 2 cases at once. Runs 4 lumped Fig. 4 cases
(N = 20, 40 s) one after another and on a pool of 2 threads, REPEATS times,
interleaved; prints the medians and their ratio.
   PYTHONPATH=build/python bench/python_threads.py [REPEATS]"""
import os
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import tethersim

CASE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "cases", "paper_closed_loop.toml")


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    cases = [tethersim.read_case(CASE, {"tether.segments": 20, "controller.outer_gain": g}) for g in (10.0, 15.0, 20.0, 25.0)]
    serial, pooled = [], []
    with ThreadPoolExecutor(2) as pool:
        for _ in range(repeats):
            t0 = time.perf_counter()
            a = [tethersim.run(c)["metrics"]["peak_tension_N"] for c in cases]
            serial.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            b = [r["metrics"]["peak_tension_N"] for r in pool.map(tethersim.run, cases)]
            pooled.append(time.perf_counter() - t0)
            assert a == b
    s, p = statistics.median(serial), statistics.median(pooled)
    print(f"4 runs (N = 20, 40 s), medians of {repeats}: serial {s:.3f} s, 2 threads {p:.3f} s, speed-up {s / p:.2f}x")


if __name__ == "__main__":
    main()
