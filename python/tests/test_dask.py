"""Sweeps on an executor: a Dask cluster of two worker processes gives the
rows of the command line's sweep of the same grid and seeds."""

from distributed import Client, LocalCluster

import stereoservo as ss
from conftest import assert_same_rows, cli_sweep


def test_a_dask_sweep_gives_the_rows_of_the_command_lines(cli, tmp_path):
    vary = {"noise.centroid_sigma_px": [0, 1.5], "controller.estimator": ["window", "kalman"]}
    expected = cli_sweep(
        cli, tmp_path, "--measure", "analytic", "--duration", "1", "--vary", "noise.centroid_sigma_px=0,1.5",
        "--vary", "controller.estimator=window,kalman", "--seeds", "2",
    )
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            rows = ss.sweep(
                "paper", vary=vary, seeds=2, measure="analytic", duration=1.0, executor=client.get_executor()
            )
    assert len(rows) == 8
    assert_same_rows(rows, expected)
    assert len(rows.summary) == 4
