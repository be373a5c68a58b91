#!/usr/bin/env python3
"""Turns a sweep over `controller.law` (and any other axes) into the
comparison of laws: compare.csv beside sweep.csv, and the table on stdout.

usage: scripts/compare.py SWEEP_DIR
  e.g. after `stereoservo sweep --vary controller.law=paper,smc_integral,...
  --vary noise.centroid_sigma_px=0,1,2 --seeds 3 --duration 20 --out DIR`

Per law and level of the other axes, over the seeds: the median (and the
max) of the worst final containment error, the median last hull entry and
image-error settling time (runs that never settle counted, not averaged),
the median control effort and peak |τ|.
"""
import csv
import statistics
import sys
from collections import defaultdict

out = sys.argv[1]
rows = list(csv.DictReader(open(f"{out}/sweep.csv")))
keys = list(rows[0])[: list(rows[0]).index("seed")]
if "controller.law" not in keys:
    sys.exit(f"{out}/sweep.csv has no controller.law column")
groups = defaultdict(list)
for r in rows:
    groups[tuple(r[k] for k in keys)].append(r)


def num(r, k):
    try:
        return float(r[k])
    except ValueError:
        return None


table = []
for point, rs in groups.items():
    ok = [r for r in rs if r["status"] == "ok"]
    err = [num(r, "max_final_containment_error_m") * 1e3 for r in ok]
    entry = [v for r in ok if (v := num(r, "max_hull_entry_time_s")) is not None]
    settle = [v for r in ok if (v := num(r, "max_image_settling_time_s")) is not None]
    median = lambda v: statistics.median(v) if v else None
    table.append({
        **dict(zip(keys, point)),
        "runs": len(rs),
        "failed": len(rs) - len(ok),
        "median_worst_containment_mm": median(err),
        "max_worst_containment_mm": max(err) if err else None,
        "runs_ending_outside_hull": len(ok) - len(entry),
        "median_last_hull_entry_s": median(entry),
        "runs_settled": len(settle),
        "median_settling_time_s": median(settle),
        "median_control_effort": median([num(r, "control_effort") for r in ok]),
        "median_peak_torque_nm": median([num(r, "max_peak_torque_nm") for r in ok]),
    })
with open(f"{out}/compare.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(table[0]))
    w.writeheader()
    for t in table:
        w.writerow({k: ("" if v is None else v) for k, v in t.items()})
fmt = lambda v, d: "—" if v is None else f"{v:.{d}f}"
others = [k for k in keys if k != "controller.law"]
print("| law | " + " | ".join(others) + " | worst containment, mm (median / max) | last hull entry, s | settled | effort, N²·m²·s | peak τ, N·m |")
print("|---" * (len(others) + 6) + "|")
for t in table:
    print(f"| {t['controller.law']} | " + " | ".join(t[k] for k in others)
          + f" | {fmt(t['median_worst_containment_mm'], 2)} / {fmt(t['max_worst_containment_mm'], 2)}"
          + f" | {fmt(t['median_last_hull_entry_s'], 2)}{' (' + str(t['runs_ending_outside_hull']) + ' outside)' if t['runs_ending_outside_hull'] else ''}"
          + f" | {t['runs_settled']}/{t['runs'] - t['failed']}" + (f" ({fmt(t['median_settling_time_s'], 1)} s)" if t['runs_settled'] else "")
          + f" | {fmt(t['median_control_effort'], 0)} | {fmt(t['median_peak_torque_nm'], 0)} |")
