#!/usr/bin/env python3
"""A markdown table of a sweep's sweep_summary.csv: per grid point the
varied keys, the number of seeds, and for each metric asked for its mean
over the seeds with the 95 % Student-t interval.

usage: scripts/summary-table.py DIR [METRIC ...]
  METRIC: a column of sweep.csv (default: max_steady_containment_rms_m,
  max_steady_containment_max_m, rms_steady_image_error_px). Lengths (…_m)
  are shown in mm, fractions (time in hull) in %. A point whose seeds all
  gave the same value (a noise-free run is deterministic) shows the value
  alone; one with a run that has no value shows "–".
"""
import csv
import math
import sys

DEFAULT = ["max_steady_containment_rms_m", "max_steady_containment_max_m", "rms_steady_image_error_px"]


def unit(metric):
    """The factor a metric is shown with, and the unit it is then in."""
    if metric.endswith("_m"):
        return 1e3, "mm"
    if "time_in_hull" in metric:
        return 100.0, "%"
    for suffix, name in (("_nm", "N·m"), ("_px", "px"), ("_s", "s"), ("control_effort", "N²·m²·s")):
        if metric.endswith(suffix):
            return 1.0, name
    return 1.0, "count"


def number(cell):
    return float(cell) if cell not in ("", None) else math.nan


def fmt(x, digits):
    return f"{x:.{digits}f}"


def cell(row, metric):
    scale, _ = unit(metric)
    mean = number(row[f"{metric}_mean"]) * scale
    low, high = (number(row[f"{metric}_ci95_{s}"]) * scale for s in ("low", "high"))
    if math.isnan(mean):
        return "–"
    digits = 3 if abs(mean) < 10 else 1
    if math.isnan(low) or high - low <= 1e-9 * max(1.0, abs(mean)):
        return fmt(mean, digits)
    return f"{fmt(mean, digits)} ({fmt(low, digits)}–{fmt(high, digits)})"


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    out, metrics = sys.argv[1], sys.argv[2:] or DEFAULT
    rows = list(csv.DictReader(open(f"{out}/sweep_summary.csv")))
    keys = list(rows[0])[: list(rows[0]).index("n")]
    head = keys + ["seeds"] + [f"{m} ({unit(m)[1]})" for m in metrics]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join([r[k] for k in keys] + [r["n"]] + [cell(r, m) for m in metrics]) + " |")


main()
