#!/usr/bin/env python3
"""Where in frequency a run's containment error lies: the worst follower's
true containment error vector (tip − Lemma 1's target) over the scenario's
metrics window, split into frequency bands (the RMS of each band, per world
axis, mm), and, where the scenario names an estimator, the same for its
neighbours' velocity errors (mm/s, the RMS over neighbours and axes).

usage: scripts/error-bands.py RUN_DIR [SCENARIO.toml] [T0]
  RUN_DIR: a `stereoservo run` output directory (timeseries.csv)
  SCENARIO.toml: the scenario the run used (default scenarios/paper.toml);
    its [[edge]]s give the containment weights −L1⁻¹L2
  T0: the start of the window, s (default 20)

Needs numpy (`pip install numpy`). Used for docs/results.md, *Estimators*:
  cargo run --release -- run --measure analytic --duration 62 --noise-px 1 \\
      --set controller.estimator=kalman --out runs/kalman-1px
  scripts/error-bands.py runs/kalman-1px
"""
import csv
import re
import sys
import tomllib

import numpy as np

BANDS = [(0.0, 0.03), (0.03, 0.06), (0.06, 0.1), (0.1, 0.3), (0.3, 1.0), (1.0, 3.0), (3.0, 1e9)]


def weights(scenario):
    """−L1⁻¹L2: follower ids, leader ids and the containment weights."""
    sc = tomllib.load(open(scenario, "rb"))
    followers = [f["id"] for f in sc["follower"]]
    leaders = [l["id"] for l in sc["leader"]]
    a = np.zeros((len(followers), len(followers)))
    b = np.zeros((len(followers), len(leaders)))
    for e in sc["edge"]:
        i, w = followers.index(e["to"]), e.get("weight", 1.0)
        if e["from"] in followers:
            a[i, followers.index(e["from"])] += w
        else:
            b[i, leaders.index(e["from"])] += w
    l1 = np.diag(a.sum(1) + b.sum(1)) - a
    return followers, leaders, np.linalg.solve(l1, b)


def band_rms(x, dt):
    """The RMS of x − mean(x) in each band (their squares sum to its variance)."""
    spectrum = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(len(x), dt)
    power = np.abs(spectrum) ** 2 * 2 / len(x) ** 2
    if len(x) % 2 == 0:
        power[-1] /= 2
    return [np.sqrt(power[(f >= lo) & (f < hi)].sum()) for lo, hi in BANDS]


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    run = sys.argv[1]
    scenario = sys.argv[2] if len(sys.argv) > 2 else "scenarios/paper.toml"
    t0 = float(sys.argv[3]) if len(sys.argv) > 3 else 20.0
    rows = list(csv.reader(open(f"{run}/timeseries.csv")))
    # An empty cell is a value that does not exist (NaN).
    names = rows[0]
    data = np.array([[float(c) if c else np.nan for c in r] for r in rows[1:]])
    col = {n: data[:, i] for i, n in enumerate(names)}
    keep = col["t"] >= t0
    t = col["t"][keep]
    dt = t[1] - t[0]
    followers, leaders, w = weights(scenario)
    lx = np.array([col[f"{l}_x"][keep] for l in leaders])
    ly = np.array([col[f"{l}_y"][keep] for l in leaders])
    errors = []
    for i, f in enumerate(followers):
        ex, ey = col[f"{f}_x"][keep] - w[i] @ lx, col[f"{f}_y"][keep] - w[i] @ ly
        errors.append((np.sqrt(np.mean(ex**2 + ey**2)), f, ex, ey))
    rms, worst, ex, ey = max(errors, key=lambda e: e[0])
    heads = " | ".join(f"{lo:g}–{hi:g} Hz" if hi < 1e9 else f"> {lo:g} Hz" for lo, hi in BANDS)
    print(f"window [{t0:g}, {t[-1]:g}] s; worst follower {worst}: RMS {rms * 1e3:.3f} mm")
    print(f"| | mean | {heads} |")
    print("|---" * (len(BANDS) + 2) + "|")
    for axis, e in (("x, mm", ex), ("y, mm", ey)):
        cells = " | ".join(f"{v * 1e3:.2f}" for v in band_rms(e, dt))
        print(f"| {worst} {axis} | {e.mean() * 1e3:+.2f} | {cells} |")
    pairs = [n[: -len("_vx")] for n in names if re.fullmatch(r".+_est_.+_vx", n)]
    if pairs:
        per = []
        for p in pairs:
            truth = p.replace("_est_", "_true_")
            for a in "xyz":
                per.append(band_rms(col[f"{p}_v{a}"][keep] - col[f"{truth}_v{a}"][keep], dt))
        cells = " | ".join(f"{v * 1e3:.2f}" for v in np.sqrt(np.mean(np.array(per) ** 2, axis=0)))
        print(f"| velocity errors, mm/s | | {cells} |")


if __name__ == "__main__":
    main()
