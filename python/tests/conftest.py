"""Shared fixtures: the command-line binary the Python results are held
against (built by `cargo build --release` if it is not there yet)."""

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli() -> Path:
    binary = ROOT / "target" / "release" / "stereoservo"
    if not binary.exists():
        subprocess.run(["cargo", "build", "--release", "--bin", "stereoservo"], cwd=ROOT, check=True)
    return binary


def run_cli(cli: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    done = subprocess.run([str(cli), *args], capture_output=True, text=True)
    if check and done.returncode != 0:
        raise AssertionError(f"{args}: exit {done.returncode}: {done.stderr}")
    return done


def cli_sweep(cli: Path, out: Path, *args: str, table: str = "sweep.csv") -> list:
    """`stereoservo sweep ARGS --quiet --out OUT` and the rows of its
    `table` (sweep.csv or sweep_summary.csv) as dicts of cells."""
    import csv

    run_cli(cli, "sweep", *args, "--quiet", "--out", str(out))
    with open(out / table) as f:
        return list(csv.DictReader(f))


def assert_same_rows(got, want) -> None:
    """Python's rows of a sweep table against the command line's cells:
    the same columns, text cells equal, numbers equal, NaN where a cell is
    empty; wall times aside."""
    import math

    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert list(g) == list(w)
        for key, cell in w.items():
            if key.startswith("wall_s"):
                continue
            value = g[key]
            if isinstance(value, str):
                assert value == cell, key
            elif isinstance(value, float) and math.isnan(value):
                assert cell == "", key
            else:
                assert float(value) == float(cell), key
