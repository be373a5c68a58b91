#!/usr/bin/env python3
"""The held-out comparison of the control laws (issue 30): every built-in
law tuned by one rule — the same search (`stereoservo.tune`), objective,
torque budget, trial count and tuning seeds — then judged on seeds the
search never saw, at several levels of centroid jitter, and written as the
Markdown table docs/results.md shows.

    pip install "./python[tune]"
    python scripts/compare.py                      # the whole study
    python scripts/compare.py --measures analytic  # without the rendered runs

Defaults: `paper`, 62 s runs (its metrics window [20, 62] s holds a whole
period of both leaders), 60 trials on seeds 0–2, judged on seeds 10–29 at
0, 1 and 2 px, analytic and rendered. Everything is resumable: the
studies live in `--storage` (SQLite in the output directory) and each
evaluation is a sweep directory written as it goes (`sweep --resume`), so
a killed comparison run again goes on where it stopped. Writes, in `--out`:
`<law>.toml` and `<law>_trials.csv` (the tuning), `eval_<law>_<measure>/`
(the held-out sweeps) and `comparison.md` (the table).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, Dict, List, Sequence

import stereoservo as ss

# What each column shows: (header, sweep_summary.csv's metric, scale, digits).
COLUMNS = [
    ("steady RMS, mm", "max_steady_containment_rms_m", 1e3, 3),
    ("steady max, mm", "max_steady_containment_max_m", 1e3, 3),
    ("effort ∫‖τ‖² dt, kN²·m²·s", "control_effort", 1e-3, 1),
    ("peak \\|τ\\|, N·m", "max_peak_torque_nm", 1.0, 0),
    ("torque variation, kN·m", "torque_variation_nm", 1e-3, 1),
    ("saturated steps", "saturated_steps", 1.0, 0),
    ("into the hull by, s", "max_hull_entry_time_s", 1.0, 2),
]

# Laws whose joints take velocity commands: no torque to compare.
VELOCITY_LAWS = {"kinematic"}
TORQUE_METRICS = {"control_effort", "max_peak_torque_nm", "torque_variation_nm", "saturated_steps"}


def seeds_arg(text: str) -> List[int]:
    """`0,1,2` or `10-29`."""
    out: List[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        elif part.strip():
            out.append(int(part))
    return out


def cell(row: Dict[str, Any], metric: str, scale: float, digits: int) -> str:
    mean = row[f"{metric}_mean"]
    if not isinstance(mean, float) or math.isnan(mean):
        return "–"
    lo, hi = row[f"{metric}_ci95_low"], row[f"{metric}_ci95_high"]

    def fmt(v: float) -> str:
        text = f"{v * scale:.{digits}f}"
        # A count's interval may reach just below zero: no "-0".
        return text.lstrip("-") if float(text) == 0 else text

    text = fmt(mean)
    if isinstance(lo, float) and not math.isnan(lo) and not fmt(lo) == fmt(hi) == text:
        text += f" ({fmt(lo)}–{fmt(hi)})"
    return text


def contiguous(seeds: Sequence[int]) -> bool:
    return list(seeds) == list(range(seeds[0], seeds[0] + len(seeds)))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="paper")
    p.add_argument("--duration", type=float, default=62.0)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a scenario key, as `run --set`")
    p.add_argument(
        "--tune-noise",
        type=float,
        default=1.0,
        help="the centroid jitter the laws are tuned at, px (default 1: with none, every seed runs alike)",
    )
    p.add_argument("--laws", default=",".join(ss.LAWS), help="comma-separated (default: every built-in law)")
    p.add_argument("--trials", type=int, default=60)
    p.add_argument("--tune-seeds", type=seeds_arg, default=[0, 1, 2])
    p.add_argument("--eval-seeds", type=seeds_arg, default=list(range(10, 30)), help="contiguous, e.g. 10-29")
    p.add_argument("--noise", default="0,1,2", help="centroid jitter levels, px")
    p.add_argument("--measures", default="analytic,rendered")
    p.add_argument("--torque-limit", type=float, default=ss.DEFAULT_TORQUE_LIMIT_NM)
    p.add_argument("--torque-variation-limit", type=float, default=ss.DEFAULT_TORQUE_VARIATION_LIMIT_NM_PER_S)
    p.add_argument("--out", type=Path, default=Path("tuned"))
    p.add_argument("--storage", help="Optuna RDB URL (default: sqlite:///OUT/tune.db)")
    args = p.parse_args()
    laws = [law for law in args.laws.split(",") if law]
    noise = [float(x) for x in args.noise.split(",")]
    measures = [m for m in args.measures.split(",") if m]
    shared = sorted(set(args.tune_seeds) & set(args.eval_seeds))
    if shared:
        print(
            f"error: seeds {','.join(map(str, shared))} are both tuned and judged on: judge on seeds the tuning never saw",
            file=sys.stderr,
        )
        return 2
    if not args.eval_seeds or not contiguous(args.eval_seeds):
        print("error: --eval-seeds must be contiguous (a sweep runs seed, seed + 1, …)", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    storage = args.storage or f"sqlite:///{(args.out / 'tune.db').resolve()}"
    scenario = ss.Scenario.load(args.scenario).with_set_args(args.set)
    base = scenario.with_set({"noise.centroid_sigma_px": args.tune_noise})

    lines = [
        f"`{args.scenario}`, {args.duration:g} s runs judged over its metrics window; every law tuned by "
        f"`stereoservo.tune` ({args.trials} trials, seeds {','.join(map(str, args.tune_seeds))} at "
        f"{args.tune_noise:g} px of centroid jitter, "
        f"plant.torque_limit = {args.torque_limit:g} N·m, torque variation at most "
        f"{args.torque_variation_limit:g} N·m/s per follower), then judged on seeds "
        f"{args.eval_seeds[0]}–{args.eval_seeds[-1]}: means over the seeds with 95 % Student-t intervals "
        f"(`python scripts/compare.py {' '.join(sys.argv[1:])}`).",
        "",
    ]
    header = ["law", "measure", "jitter, px", *[c[0] for c in COLUMNS], "tuned gains"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for law in laws:
        result = ss.tune(
            law,
            base,
            trials=args.trials,
            seeds=args.tune_seeds,
            storage=storage,
            out=args.out,
            duration=args.duration,
            torque_limit=args.torque_limit,
            torque_variation_limit=args.torque_variation_limit,
            sampler_seed=0,
            command=" ".join(["python scripts/compare.py", *sys.argv[1:]]),
        )
        gains = ", ".join(f"{k.split('.')[-1]} = {v:.4g}" for k, v in result.best_gains.items())
        if result.best_trial is None:
            gains += " (no feasible trial: the scenario's own)"
        print(f"{law}: tuned, {gains}", flush=True)
        tuned = ss.Scenario.load(str(result.toml_path)).with_set({"seed": args.eval_seeds[0]})
        for measure in measures:
            sweep = ss.sweep(
                tuned,
                {"noise.centroid_sigma_px": noise},
                seeds=len(args.eval_seeds),
                measure=measure,
                out=args.out / f"eval_{law}_{measure}",
                resume=(args.out / f"eval_{law}_{measure}" / "sweep.csv").exists(),
            )
            for row in sweep.summary:
                cells = [
                    "–" if law in VELOCITY_LAWS and metric in TORQUE_METRICS else cell(row, metric, scale, digits)
                    for _, metric, scale, digits in COLUMNS
                ]
                name = f"`{law}`" + (" (joint velocities)" if law in VELOCITY_LAWS else "")
                lines.append(
                    "| " + " | ".join([name, measure, f"{row['noise.centroid_sigma_px']:g}", *cells, gains]) + " |"
                )
            print(f"{law}, {measure}: judged", flush=True)
    table = "\n".join(lines) + "\n"
    (args.out / "comparison.md").write_text(table, encoding="utf-8")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
