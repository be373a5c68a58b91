#!/usr/bin/env python3
"""The std of each follower's τ1 over the last 10 s of a run's timeseries.csv.

usage: scripts/tau-std.py DIR [DIR ...]   (README.md, `accel_filter_s`)
"""
import csv
import statistics
import sys

for path in sys.argv[1:]:
    with open(f"{path}/timeseries.csv") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], rows[1:]
    end = float(data[-1][0])
    cols = [i for i, h in enumerate(header) if h.endswith("_tau1")]
    stds = []
    for i in cols:
        v = [float(r[i]) for r in data if float(r[0]) >= end - 10.0]
        stds.append(statistics.pstdev(v))
    print(f"{path}: tau1 std last 10 s " + " / ".join(f"{s:.2f}" for s in stds) + " N m")
