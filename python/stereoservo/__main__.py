"""``python -m stereoservo``: the package's commands (``tune``)."""

from __future__ import annotations

import argparse
import sys
from typing import List, Optional, Sequence

from . import _stereoservo as _core
from ._stereoservo import Scenario
from ._tune import DEFAULT_TORQUE_LIMIT_NM, DEFAULT_TORQUE_VARIATION_LIMIT_NM_PER_S, tune


def _seeds(text: str) -> List[int]:
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds takes integers separated by commas, got {text!r}") from None


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m stereoservo tune …``: exit 0 when done, 2 on bad input
    (the message on stderr, as the command line's)."""
    p = argparse.ArgumentParser(prog="python -m stereoservo", description="stereoservo from Python")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("tune", help="tune a law's gains (Optuna): the same search, objective and torque budget for every law")
    t.add_argument("--law", required=True, help=f"the law to tune: {', '.join(_core.LAWS)}")
    t.add_argument("--scenario", default="paper", help="a built-in scenario's name or a TOML file (default paper)")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a scenario key, as stereoservo run --set")
    t.add_argument("--duration", type=float, help="simulated seconds per run (paper: 62 reaches its metrics window)")
    t.add_argument("--measure", default="analytic", help="analytic (default) or rendered")
    t.add_argument("--trials", type=int, default=60, help="complete trials the study is to hold (default 60)")
    t.add_argument("--seeds", type=_seeds, default=[0, 1, 2], help="seeds every trial runs, e.g. 0,1,2 (default)")
    t.add_argument("--storage", help="Optuna RDB URL (sqlite:///tune.db): resumable, shared by processes")
    t.add_argument("--study-name", help="the study's name in the storage (default: the law)")
    t.add_argument("--out", default="tuned", help="where <law>.toml and <law>_trials.csv go (default tuned/)")
    t.add_argument("--torque-limit", type=float, default=DEFAULT_TORQUE_LIMIT_NM, help="plant.torque_limit of every run, N·m")
    t.add_argument(
        "--torque-variation-limit",
        type=float,
        default=DEFAULT_TORQUE_VARIATION_LIMIT_NM_PER_S,
        help="the most torque variation per second a feasible trial shows, N·m/s",
    )
    t.add_argument("--jobs", type=int, help="runs at a time (default: one per seed, at most the cores)")
    t.add_argument(
        "--sampler-seed",
        type=int,
        help="seed of the TPE sampler, offset by the trials the study holds (default: fresh randomness)",
    )
    args = p.parse_args(argv)
    try:
        _core.search_space(args.law)  # an unknown law, named as such
        # The law first: a gain of it is a key only where a follower runs it.
        sc = Scenario.load(args.scenario).with_set({"controller.law": args.law}).with_set_args(args.set)
        result = tune(
            args.law,
            sc,
            trials=args.trials,
            seeds=args.seeds,
            storage=args.storage,
            out=args.out,
            measure=args.measure,
            duration=args.duration,
            torque_limit=args.torque_limit,
            torque_variation_limit=args.torque_variation_limit,
            study_name=args.study_name,
            jobs=args.jobs,
            sampler_seed=args.sampler_seed,
            command="python -m stereoservo " + " ".join(sys.argv[1:] if argv is None else argv),
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if result.best_value_m is None:
        print(f"{result.law}: no feasible trial; wrote {result.toml_path} and {result.trials_csv_path}")
    else:
        gains = ", ".join(f"{k} = {v:.6g}" for k, v in result.best_gains.items())
        print(
            f"{result.law}: best trial {result.best_trial}, {result.best_value_m * 1e3:.4f} mm ({gains}); "
            f"wrote {result.toml_path} and {result.trials_csv_path}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
