"""The Python package against the command line: the same numbers, the
same images, the same refusals."""

import csv
import json
import math

import numpy as np
import pytest

import stereoservo as ss
from conftest import assert_same_rows, cli_sweep, run_cli
from png import read_png

# Wall-clock and memory figures differ from run to run.
VOLATILE = {"timing", "memory"}


def stable(summary):
    return {k: v for k, v in summary.items() if k not in VOLATILE}


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {name: np.array([float(r[k]) if r[k] else math.nan for r in body]) for k, name in enumerate(header)}


@pytest.mark.parametrize("measure", ["analytic", "rendered"])
def test_run_gives_the_numbers_of_the_command_line(cli, tmp_path, measure):
    out = tmp_path / "cli"
    run_cli(cli, "run", "--measure", measure, "--duration", "2", "--seed", "3", "--quiet", "--no-mcap", "--out", str(out))
    result = ss.run("paper", measure=measure, duration=2.0, seed=3)
    expected = json.loads((out / "summary.json").read_text())
    assert stable(result.summary) == stable(expected)
    assert result.events == expected["event_log"]
    table = read_csv(out / "timeseries.csv")
    assert list(result.timeseries) == list(table)
    for name, column in table.items():
        # The CSV prints the shortest representation that round-trips.
        np.testing.assert_array_equal(result.timeseries[name], column, err_msg=name)


def test_out_writes_the_usual_outputs_and_none_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ss.run("paper", measure="analytic", duration=0.5)
    assert list(tmp_path.iterdir()) == []
    out = tmp_path / "run"
    ss.run("paper", measure="analytic", duration=0.5, out=out)
    assert {p.name for p in out.iterdir()} >= {"summary.json", "timeseries.csv", "run.mcap", "plots"}
    # An earlier run's outputs are refused unless forced, as on the command line.
    with pytest.raises(ValueError, match="already holds output"):
        ss.run("paper", measure="analytic", duration=0.5, out=out)
    ss.run("paper", measure="analytic", duration=0.5, out=out, force=True)


def test_render_gives_the_images_and_features_of_the_command_line(cli, tmp_path):
    run_cli(cli, "render", "--scenario", "wide_lens", "--t", "1.5", "--quiet", "--out", str(tmp_path))
    frame = ss.render(ss.Scenario.load("wide_lens"), t=1.5)
    names = {p.stem for p in tmp_path.glob("*.png")}
    assert set(frame.images) == names
    for name, image in frame.images.items():
        assert image.dtype == np.uint8 and image.shape[2] == 3
        np.testing.assert_array_equal(image, read_png(tmp_path / f"{name}.png"), err_msg=name)
    assert frame.features == json.loads((tmp_path / "features.json").read_text())


def test_scenarios_load_set_and_round_trip():
    sc = ss.Scenario.load("paper")
    assert sc.name == "paper" and sc.followers == ["F1", "F2", "F3", "F4"] and sc.leaders == ["L1", "L2", "L3"]
    changed = sc.with_set({"duration": 3.5, "noise.centroid_sigma_px": 1, "camera.distortion": [-0.1, 0, 0, 0, 0]})
    assert changed.duration == 3.5 and sc.duration == 20.0
    again = ss.Scenario.from_toml(changed.to_toml())
    assert again.to_toml() == changed.to_toml() and again.duration == 3.5


def cli_error(cli, *args):
    done = run_cli(cli, *args, check=False)
    assert done.returncode == 2, done.stderr
    return done.stderr.strip().removeprefix("error: ")


def test_bad_input_raises_value_error_with_the_message_of_the_command_line(cli):
    sc = ss.Scenario.load("paper")
    for key, value, literal in [
        ("noise.nope", 1, "1"),
        ("duration", "long", '"long"'),
        ("controller.kv", float("nan"), "nan"),
        ("camera.distortion", [-0.6, 0.0, 0.0, 0.0, 0.0], "[-0.6, 0.0, 0.0, 0.0, 0.0]"),
    ]:
        with pytest.raises(ValueError) as raised:
            sc.with_set({key: value})
        expected = cli_error(cli, "check", "--set", f"{key}={literal}")
        assert str(raised.value) == expected
        assert key.split(".")[-1] in str(raised.value)
    with pytest.raises(ValueError, match="no TOML value"):
        sc.with_set({"duration": object()})
    with pytest.raises(ValueError, match="measure"):
        ss.run(sc, measure="psychic")
    with pytest.raises(ValueError, match="no scenario file or built-in"):
        ss.Scenario.load("no-such-scenario")
    with pytest.raises(ValueError):
        ss.Scenario.from_toml("duration = ")
    with pytest.raises(ValueError, match="t must be"):
        ss.render(sc, t=-1.0)


def test_sweep_gives_the_rows_of_the_command_line(cli, tmp_path):
    expected = cli_sweep(
        cli, tmp_path, "--measure", "analytic", "--duration", "1", "--vary", "noise.centroid_sigma_px=0,1.5",
        "--seeds", "2",
    )
    rows = ss.sweep("paper", vary={"noise.centroid_sigma_px": [0, 1.5]}, seeds=2, measure="analytic", duration=1.0)
    assert len(rows) == len(expected) == 4
    assert_same_rows(rows, expected)
    assert rows.rows == list(rows)
    with pytest.raises(ValueError, match="at least 1"):
        ss.sweep("paper", vary={"duration": [1.0]}, seeds=0)
    with pytest.raises(ValueError, match="act on rendered images"):
        ss.sweep("paper", vary={"noise.pixel_sigma": [1.0]}, seeds=1, measure="analytic")


def test_sweep_rows_come_typed_the_same_on_threads_and_on_an_executor():
    # The axes' values as vary gave them (a whole float stays a float, an
    # int an int), the seed, the counts and n ints, every measure a float
    # (a whole one too; NaN where it has none), status and signal strings.
    import concurrent.futures

    counts = {"lost_measurements", "path_crossings", "saturated_steps"}
    vary = {"noise.centroid_sigma_px": [1.0, 2], "controller.estimator": ["window"]}
    local = ss.sweep("paper", vary=vary, seeds=1, measure="analytic", duration=1.0)
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        shipped = ss.sweep("paper", vary=vary, seeds=1, measure="analytic", duration=1.0, executor=pool)
    for rows in (local, shipped):
        assert [(r["noise.centroid_sigma_px"], r["controller.estimator"]) for r in rows] == [(1.0, "window"), (2, "window")]
        assert [type(r["noise.centroid_sigma_px"]) for r in rows] == [float, int]
        for row in rows:
            assert type(row["seed"]) is int and row["status"] == "ok" and row["signal"] == ""
            numbers = list(row)[list(row).index("status") + 1 : list(row).index("signal")]
            assert numbers[-1] == "wall_s" and type(row["wall_s"]) is float
            for name in numbers:
                value = row[name]
                if name in counts:
                    assert type(value) is int or (type(value) is float and math.isnan(value)), name
                else:
                    assert type(value) is float, name
        assert [type(p["n"]) for p in rows.summary] == [int, int]
        assert all(type(v) is float for p in rows.summary for k, v in p.items() if k.endswith(("_mean", "_std")))
    strip = lambda rows: [{k: v for k, v in r.items() if not k.startswith("wall_s")} for r in rows]
    assert json.dumps(strip(local)) == json.dumps(strip(shipped))
    assert json.dumps(strip(local.summary)) == json.dumps(strip(shipped.summary))


def test_a_python_paper_law_without_rbf_equals_the_built_in_one():
    sc = ss.Scenario.load("paper")
    p = {"kv": 50.0, "gamma": 0.2}
    gain = p["kv"] + 0.5 / p["gamma"] ** 2
    seen = []

    def law(o):
        seen.append((o.follower, o.t))
        assert o.q.shape == (2,) and o.M.shape == (2, 2) and o.m_d.shape == (3,)
        if o.m is not None:
            assert o.robot_jacobian.shape == (3, 2) and np.allclose(o.e, o.m_d - o.m)
        return o.M @ o.qddot_r + o.C @ o.qdot_r + o.G - gain * o.s

    mine = ss.run(sc, measure="analytic", duration=3.0, controller=law)
    theirs = ss.run(sc.with_set({"controller.rbf": False}), measure="analytic", duration=3.0)
    assert len(seen) == 4 * 3000 and {f for f, _ in seen} == {"F1", "F2", "F3", "F4"}
    for name, column in theirs.timeseries.items():
        np.testing.assert_allclose(mine.timeseries[name], column, rtol=0, atol=1e-9, err_msg=name)
    # One follower only: the others keep the scenario's law (the RBF on;
    # at t = 0, before any motion couples them, each torque is its own law's).
    only = ss.run(sc, measure="analytic", duration=1.0, controller={"F2": law})
    base = ss.run(sc, measure="analytic", duration=1.0)
    for k in (1, 2):
        assert only.timeseries[f"F1_tau{k}"][0] == base.timeseries[f"F1_tau{k}"][0]
        assert abs(only.timeseries[f"F2_tau{k}"][0] - theirs.timeseries[f"F2_tau{k}"][0]) <= 1e-9


def test_a_failing_python_controller_stops_the_run_and_says_where():
    sc = ss.Scenario.load("paper")

    def boom(o):
        if o.t >= 0.5:
            raise KeyError("no such gain")
        return [0.0, 0.0]

    with pytest.raises(RuntimeError, match=r"F1 at t = 0.5000 s: the controller raised") as raised:
        ss.run(sc, measure="analytic", duration=1.0, controller=boom)
    assert isinstance(raised.value.__cause__, KeyError)
    with pytest.raises(ValueError, match=r"F1 at t = 0.0000 s: .*expected 2 finite values"):
        ss.run(sc, measure="analytic", duration=1.0, controller=lambda o: [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"expected 2 finite values"):
        ss.run(sc, measure="analytic", duration=1.0, controller=lambda o: [float("nan"), 0.0])
    with pytest.raises(ValueError, match="not a sequence of 2 floats"):
        ss.run(sc, measure="analytic", duration=1.0, controller=lambda o: "left")
    with pytest.raises(ValueError, match="no follower `F9`"):
        ss.run(sc, measure="analytic", duration=1.0, controller={"F9": boom})
    with pytest.raises(ValueError, match="callable"):
        ss.run(sc, measure="analytic", duration=1.0, controller=42)


def test_containment_env_passes_gymnasiums_checker_and_is_deterministic():
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import stereoservo.gym  # registers stereoservo/Containment-v0

    env = gymnasium.make("stereoservo/Containment-v0", scenario="paper", follower="F2")
    check_env(env.unwrapped, skip_render_check=True)
    actions = [np.array([20.0 * math.sin(0.01 * k), -10.0]) for k in range(200)]

    def episode(seed):
        obs, _ = env.reset(seed=seed)
        trajectory = [obs]
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            assert np.isfinite(reward) and not truncated
            trajectory.append(obs)
        return np.array(trajectory)

    first, second = episode(7), episode(7)
    np.testing.assert_array_equal(first, second)
    assert first.shape == (201, 8) and np.any(first[1:, 6:] != first[0, 6:]), "the follower moved"
    env.close()
    with pytest.raises(ValueError, match="no follower `F9`"):
        stereoservo.gym.ContainmentEnv(follower="F9")


def test_sweep_summary_is_the_command_lines_and_its_interval_is_student_t(cli, tmp_path):
    expected = cli_sweep(
        cli, tmp_path, "--measure", "analytic", "--duration", "2", "--set", "metrics.window=[1.0]",
        "--noise-px", "1", "--seeds", "3", table="sweep_summary.csv",
    )
    sc = ss.Scenario.load("paper").with_set({"metrics.window": [1.0]})
    result = ss.sweep(sc, vary={"noise.centroid_sigma_px": [1]}, seeds=3, measure="analytic", duration=2.0)
    assert len(result.summary) == len(expected) == 1
    got, want = result.summary[0], expected[0]
    assert list(got) == list(want)
    assert got["n"] == 3
    for key, cell in want.items():
        if key.startswith("wall_s"):
            continue
        value = got[key]
        if isinstance(value, float) and math.isnan(value):
            assert cell == "", key
        else:
            assert float(value) == float(cell), key
    # The interval of the mean over three seeds: t(0.975, 2) = 4.3027.
    rms = [r["max_steady_containment_rms_m"] for r in result]
    mean = sum(rms) / 3
    std = math.sqrt(sum((x - mean) ** 2 for x in rms) / 2)
    half = 4.302652729911275 * std / math.sqrt(3)
    assert got["max_steady_containment_rms_m_mean"] == pytest.approx(mean, rel=1e-12)
    assert got["max_steady_containment_rms_m_ci95_low"] == pytest.approx(mean - half, rel=1e-9)
    assert got["max_steady_containment_rms_m_ci95_high"] == pytest.approx(mean + half, rel=1e-9)


def _static_paper(duration=20.0):
    sc = ss.Scenario.load("paper")
    sets = {"duration": duration}
    for leader in ("L1", "L2", "L3"):
        sets[f"leader.{leader}.amplitude"] = [0.0, 0.0]
    return sc.with_set(sets)


def test_a_python_estimator_drives_the_followers_where_lemma_1_puts_its_offset():
    calls = []

    def measured(offset):
        def estimate(inp):
            calls.append(inp.measured)
            if not inp.measured:
                return None
            assert inp.covariance.shape == (3, 3) and inp.capture_t <= inp.t
            p = np.array(inp.position) + np.array([offset, 0.0, 0.0])
            return p, [0.0, 0.0, 0.0]

        return estimate

    sc = _static_paper()
    base = ss.run(sc, measure="analytic", estimator=measured(0.0))
    # 1 cm: the offsets add up along the path to 2.6–4.2 cm, where every
    # neighbour stays in view (5 cm would take the followers 13–21 cm
    # away, past their neighbours' fields of view).
    calls.clear()
    shifted = ss.run(sc, measure="analytic", estimator=measured(0.01))
    assert calls and all(calls), (sum(calls), len(calls))
    # Every neighbour 1 cm further along x: each follower's equilibrium
    # satisfies deg_i x_i − Σ_j a_ij x_j = deg_i δ (leaders fixed), i.e.
    # L1 Δx_F = D 1 δ for the followers' Laplacian block L1.
    laplacian = np.array([[2, -1, 0, 0], [-1, 3, -1, 0], [0, -1, 2, -1], [0, 0, -1, 2]], dtype=float)
    degree = np.array([2.0, 3.0, 2.0, 2.0])
    predicted = np.linalg.solve(laplacian, degree * 0.01)
    for k, f in enumerate(("F1", "F2", "F3", "F4")):
        dx = shifted.timeseries[f"{f}_x"][-1] - base.timeseries[f"{f}_x"][-1]
        dy = shifted.timeseries[f"{f}_y"][-1] - base.timeseries[f"{f}_y"][-1]
        assert abs(dx - predicted[k]) < 1e-4, (f, dx, predicted[k])
        assert abs(dy) < 1e-4, (f, dy)


def test_a_python_estimator_that_returns_a_wrong_shape_or_nan_is_a_value_error_naming_it():
    sc = ss.Scenario.load("paper").with_set({"duration": 0.5})
    with pytest.raises(ValueError, match=r"F1's estimator of F2 at t = 0\.0000 s: the estimator returned"):
        ss.run(sc, measure="analytic", estimator=lambda inp: ([0.0, 0.0], [0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="expected \\(position, velocity\\)"):
        ss.run(sc, measure="analytic", estimator={"F2": lambda inp: ([0.0, 0.0, float("nan")], [0.0, 0.0, 0.0])})

    def raising(inp):
        raise KeyError("boom")

    with pytest.raises(RuntimeError, match="the estimator raised"):
        ss.run(sc, measure="analytic", estimator=raising)
    with pytest.raises(ValueError, match="no follower `F9`"):
        ss.run(sc, measure="analytic", estimator={"F9": raising})
