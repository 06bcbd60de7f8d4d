#!/usr/bin/python3
"""Compares two HDF5 files dataset for dataset and attribute for attribute
(wall times excepted, as they differ between any two runs). Exit 0 when
they are identical, 1 with the differing names otherwise.
   scripts/h5_same.py A.h5 B.h5 [--label TEXT]"""
import argparse
import sys

import h5py
import numpy as np


def items(f):
    out = {}

    def visit(name, obj):
        if "wall_time" in name:
            return
        for k, v in obj.attrs.items():
            if "wall_time" not in k:
                out[name + "@" + k] = v
        if isinstance(obj, h5py.Dataset):
            out[name] = obj[()]

    for k, v in f.attrs.items():
        if "wall_time" not in k:
            out["/@" + k] = v
    f.visititems(visit)
    return out


def same(x, y):
    x, y = np.asarray(x), np.asarray(y)
    return x.shape == y.shape and np.array_equal(x, y, equal_nan=x.dtype.kind == "f")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--label", default="h5_same")
    args = ap.parse_args()
    with h5py.File(args.a, "r") as fa, h5py.File(args.b, "r") as fb:
        x, y = items(fa), items(fb)
    bad = [k for k in x if k not in y or not same(x[k], y[k])] + [k for k in y if k not in x]
    if bad:
        print(f"{args.label}: {len(bad)} datasets or attributes differ, e.g. {bad[:5]}", file=sys.stderr)
        return 1
    print(f"{args.label}: identical ({len(x)} datasets and attributes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
