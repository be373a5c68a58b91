"""A killed run, recovered: the Python `mcap` reader iterates the rebuilt
run.mcap to its end, with the Foxglove schemas, to about a second of
simulated time before the kill."""

import json
import subprocess
import time

from mcap.reader import make_reader

from conftest import run_cli


def test_a_killed_run_recovers_to_an_mcap_the_python_reader_reads_to_its_end(cli, tmp_path):
    out = tmp_path / "run"
    child = subprocess.Popen([str(cli), "run", "--measure", "analytic", "--duration", "600", "--quiet", "--out", str(out)])
    deadline = time.monotonic() + 60
    while not (out / "timeseries.csv.partial").exists():
        assert time.monotonic() < deadline, "the run wrote nothing in a minute"
        time.sleep(0.02)
    time.sleep(1.0)
    child.kill()  # SIGKILL
    child.wait()
    done = run_cli(cli, "recover", str(out))
    assert "summary.json says interrupted" in done.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    last_row = summary["recovered"]["last_row_t_s"]
    count, last, schemas = 0, 0, set()
    with open(out / "run.mcap", "rb") as f:
        for schema, _channel, message in make_reader(f).iter_messages():
            count += 1
            last = max(last, message.log_time)
            if schema is not None:
                schemas.add(schema.name)
    assert count == summary["recovered"]["mcap_messages"] > 0
    # The kill cut both files about when it came: run.mcap at its last
    # chunk (one a simulated second), timeseries.csv at its buffer's end.
    assert abs(last * 1e-9 - last_row) < 1.1, (last * 1e-9, last_row)
    assert {"foxglove.FrameTransforms", "foxglove.SceneUpdate", "foxglove.Log"} <= schemas
