"""A sweep spread over a Dask cluster: every point of the grid is shipped to
a worker as its scenario's TOML and comes back as its row of sweep.csv, the
same rows as `stereoservo sweep` of the same grid and seeds.

    pip install "./python[dask]"
    python python/examples/dask_sweep.py

Here the cluster is two worker processes on this machine. On a SLURM
cluster the code is the same but for the cluster line (dask-jobqueue):

    from dask_jobqueue import SLURMCluster
    cluster = SLURMCluster(cores=1, memory="4GB", walltime="01:00:00")
    cluster.scale(jobs=32)
"""

from distributed import Client, LocalCluster

import stereoservo as ss


def main() -> None:
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            rows = ss.sweep(
                "paper",
                vary={"noise.centroid_sigma_px": [0.0, 1.0], "controller.estimator": ["window", "kalman"]},
                seeds=3,
                measure="analytic",
                duration=62.0,
                executor=client.get_executor(),
            )
    for point in rows.summary:
        print(
            f"{point['noise.centroid_sigma_px']:>4} px  {point['controller.estimator']:<7}"
            f"  worst steady RMS {point['max_steady_containment_rms_m_mean'] * 1e3:.3f} mm"
            f"  ({point['max_steady_containment_rms_m_ci95_low'] * 1e3:.3f}"
            f"–{point['max_steady_containment_rms_m_ci95_high'] * 1e3:.3f})"
        )


if __name__ == "__main__":
    main()
