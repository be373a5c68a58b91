"""Sweeps on an executor: a Dask cluster of two worker processes gives the
rows of the command line's sweep of the same grid and seeds."""

import concurrent.futures
import csv

import pytest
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


def test_an_executor_sweep_writes_rows_as_they_arrive_and_resumes_to_the_whole_sweep(cli, tmp_path):
    vary = {"noise.centroid_sigma_px": [0, 1.5]}
    expected = cli_sweep(
        cli, tmp_path / "cli", "--measure", "analytic", "--duration", "1", "--noise-px", "0,1.5", "--seeds", "3",
    )
    out = tmp_path / "py"
    # A first try that ran only part of the grid: its rows are on disk.
    ss.sweep("paper", vary={"noise.centroid_sigma_px": [0]}, seeds=3, measure="analytic", duration=1.0, out=out)
    with pytest.raises(ValueError, match="holds another sweep"):
        ss.sweep("paper", vary=vary, seeds=3, measure="analytic", duration=1.0, out=out, resume=True)
    # The whole grid, stopped after its first point's rows (the kill the
    # command line's test makes): sweep.csv holds what landed.
    ss.sweep("paper", vary=vary, seeds=3, measure="analytic", duration=1.0, out=out, force=True)
    lines = (out / "sweep.csv").read_text().splitlines()
    (out / "sweep.csv").write_text("\\n".join(lines[:3]) + "\\n")
    with concurrent.futures.ProcessPoolExecutor(max_workers=2) as pool:
        rows = ss.sweep(
            "paper", vary=vary, seeds=3, measure="analytic", duration=1.0, out=out, resume=True, executor=pool
        )
    assert_same_rows(rows, expected)
    assert_same_rows(list(csv.DictReader(open(out / "sweep.csv"))), expected)
    assert (out / "sweep_summary.csv").exists() and (out / "sweep.png").exists()
