"""A centroid-noise sweep of the paper's scenario, spread over processes.

    python python/examples/noise_sweep.py [--workers 2] [--seeds 3]

Each worker process runs ``stereoservo.sweep`` on one noise level (the
library runs a level's seeds on its own threads too). On a cluster the
same grid runs as a job array from the command line, one shard per task,
then one merge:

    stereoservo sweep --measure analytic --vary noise.centroid_sigma_px=0,0.5,1,2 \\
        --seeds 3 --shard $SLURM_ARRAY_TASK_ID/4 --out sweep
    stereoservo sweep merge sweep/sweep_shard_*_of_4.csv --out sweep
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import stereoservo

LEVELS = [0.0, 0.5, 1.0, 2.0]


def one_level(level: float, seeds: int, duration: float) -> stereoservo.SweepResult:
    import stereoservo as ss

    return ss.sweep(
        "paper", vary={"noise.centroid_sigma_px": [level]}, seeds=seeds, jobs=1, measure="analytic", duration=duration
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=3)
    # 62 s: `paper` judges its steady state from 20 s on ([metrics] window),
    # a whole period of both leaders.
    parser.add_argument("--duration", type=float, default=62.0)
    args = parser.parse_args()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(one_level, level, args.seeds, args.duration) for level in LEVELS]
        results = [f.result() for f in futures]
    print(f"{'σ px':>6} {'seeds':>5}  worst follower's steady RMS containment error, mm (95 % interval)")
    for result in results:
        p = result.summary[0]

        def mm(key: str) -> float:
            return 1e3 * float(p[f"max_steady_containment_rms_m_{key}"])

        print(f"{p['noise.centroid_sigma_px']:>6} {p['n']:>5}  {mm('mean'):.3f} ({mm('ci95_low'):.3f}–{mm('ci95_high'):.3f})")
