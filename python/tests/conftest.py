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
