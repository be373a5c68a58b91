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

import argparse
from concurrent.futures import ProcessPoolExecutor

LEVELS = [0.0, 0.5, 1.0, 2.0]


def one_level(level: float, seeds: int, duration: float):
    import stereoservo as ss

    return ss.sweep(
        "paper", vary={"noise.centroid_sigma_px": [level]}, seeds=seeds, jobs=1, measure="analytic", duration=duration
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    args = parser.parse_args()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(one_level, level, args.seeds, args.duration) for level in LEVELS]
        rows = [row for f in futures for row in f.result()]
    print(f"{'σ px':>6} {'seed':>5} {'max containment mm':>19} {'status':>8}")
    for r in rows:
        print(
            f"{r['noise.centroid_sigma_px']:>6} {r['seed']:>5} "
            f"{1e3 * r['max_final_containment_error_m']:>19.3f} {r['status']:>8}"
        )
