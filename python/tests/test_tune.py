"""`stereoservo.tune` and `python -m stereoservo tune` (Optuna): the search
space from the library, the objective and constraints, the files, a
resumable study and the refusals. Short analytic runs of `paper` (3 s,
judged over [2, 3] s) keep each trial to a fraction of a second."""

import csv
import math
import subprocess
import sys

import pytest

import stereoservo as ss

from conftest import ROOT, run_cli

optuna = pytest.importorskip("optuna")

SHORT = {"duration": 3.0, "metrics.window": [2.0]}
# A 3 s run is mostly its transient, whose torque variation per second is
# several times a 62 s run's: the default limit would refuse every trial.
LOOSE = 1e5


def short_paper() -> ss.Scenario:
    return ss.Scenario.load("paper").with_set(SHORT)


def score(sc: ss.Scenario, seeds) -> float:
    values = []
    for seed in seeds:
        r = ss.run(sc.with_set({"seed": seed}), measure="analytic")
        values.append(r.summary["max_steady_containment_rms_m"])
    return sum(values) / len(values)


def test_the_search_space_is_the_librarys_and_every_key_sets_a_gain():
    assert set(ss.LAWS) == {"paper", "smc_integral", "computed_torque", "pd_gravity", "kinematic", "oracle"}
    sc = short_paper()
    for law in ss.LAWS:
        space = ss.search_space(law)
        assert space, law
        gains = dict(sc.gains(law))
        assert list(gains) == [k for k, _, _ in space]
        for key, low, high in space:
            assert 0 < low < gains[key] < high, (law, key)
            running = sc.with_set({"controller.law": law})
            assert dict(running.with_set({key: low * 2}).gains(law))[key] == low * 2
    with pytest.raises(ValueError, match=r"unknown law `pid`.*computed_torque"):
        ss.search_space("pid")
    # docs/scenario.md's table (generated from the same declaration) says the same.
    text = (ROOT / "docs" / "scenario.md").read_text()
    table = text.split("## Tuning ranges", 1)[1]
    documented = {}
    for line in table.splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0] in ss.LAWS:
            documented.setdefault(cells[0], []).append((cells[1], float(cells[2]), float(cells[3])))
    assert documented == {law: ss.search_space(law) for law in ss.LAWS}


def test_tune_writes_the_best_feasible_gains_as_a_scenario_that_reproduces_its_score(tmp_path):
    seeds = (0, 1)
    result = ss.tune(
        "computed_torque", short_paper(), trials=5, seeds=seeds, out=tmp_path, torque_variation_limit=LOOSE
    )
    with open(result.trials_csv_path) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5 and all(r["state"] == "complete" for r in rows)
    # The first trial is the scenario's own gains.
    own = dict(short_paper().gains("computed_torque"))
    assert all(math.isclose(float(rows[0][k]), v) for k, v in own.items())
    feasible = [r for r in rows if r["feasible"] == "True"]
    assert feasible, "the paper's gains are within the default torque budget"
    best = min(feasible, key=lambda r: float(r["score_m"]))
    assert result.best_trial == int(best["trial"])
    assert result.best_value_m == pytest.approx(float(best["score_m"]), rel=1e-12)
    for key, (low, high) in {k: (lo, hi) for k, lo, hi in ss.search_space("computed_torque")}.items():
        assert low <= result.best_gains[key] <= high
        assert float(best[key]) == pytest.approx(result.best_gains[key], rel=1e-12)
    # Each seed's score is its run's worst-follower RMS, and the score their mean.
    per_seed = [float(best[f"seed_{s}_m"]) for s in seeds]
    assert float(best["score_m"]) == pytest.approx(sum(per_seed) / len(per_seed), rel=1e-12)
    # The tuned scenario file runs as the best trial did.
    text = result.toml_path.read_text()
    assert "--set controller.ct_kd=" in text and "--set plant.torque_limit=200.0" in text
    tuned = ss.Scenario.load(str(result.toml_path))
    assert tuned.torque_limit == 200.0
    assert score(tuned, seeds) == pytest.approx(result.best_value_m, rel=1e-12)


def test_a_study_in_sqlite_resumes_to_its_trial_count_and_refuses_other_settings(cli, tmp_path):
    storage = f"sqlite:///{tmp_path / 'tune.db'}"
    first = ss.tune("kinematic", short_paper(), trials=8, seeds=(0,), storage=storage, out=tmp_path)
    assert [r["trial"] for r in first.trials] == list(range(8))
    again = ss.tune("kinematic", short_paper(), trials=12, seeds=(0,), storage=storage, out=tmp_path)
    assert [r["trial"] for r in again.trials] == list(range(12))
    assert again.trials[:8] == first.trials, "the first 8 trials are kept as they were"
    drawn = [r["controller.lambda"] for r in again.trials]
    assert len(set(drawn)) == len(drawn), "no trial repeated"
    done = ss.tune("kinematic", short_paper(), trials=12, seeds=(0,), storage=storage, out=tmp_path)
    assert len(done.trials) == 12, "a study that holds its trials runs no more"
    # The tuned scenario passes `check`, and runs as its best trial did.
    run_cli(cli, "check", "--scenario", str(again.toml_path))
    assert score(ss.Scenario.load(str(again.toml_path)), (0,)) == pytest.approx(again.best_value_m, rel=1e-12)
    with pytest.raises(ValueError, match=r"seeds: \[0\] there, \[0, 1\] now"):
        ss.tune("kinematic", short_paper(), trials=12, seeds=(0, 1), storage=storage, out=tmp_path)
    with pytest.raises(ValueError, match="the scenario"):
        ss.tune("kinematic", short_paper().with_set({"dt": 0.0005}), trials=12, seeds=(0,), storage=storage, out=tmp_path)


def test_trials_over_the_torque_variation_limit_are_never_the_best(tmp_path):
    result = ss.tune(
        "paper", short_paper(), trials=3, seeds=(0,), out=tmp_path, torque_variation_limit=1e-3
    )
    assert result.best_trial is None and result.best_value_m is None
    assert all(r["feasible"] is False and r["max_torque_variation_nm_per_s"] > 1e-3 for r in result.trials)
    # The file still says what it holds: the scenario's own gains.
    assert "no feasible trial yet" in result.toml_path.read_text()
    assert result.best_gains == dict(short_paper().gains("paper"))


def test_bad_input_is_a_value_error_and_exit_code_2_from_the_command(tmp_path):
    with pytest.raises(ValueError, match="metrics window"):
        ss.tune("kinematic", "paper", trials=1, seeds=(0,), out=tmp_path)
    with pytest.raises(ValueError, match="seeds must be distinct"):
        ss.tune("kinematic", short_paper(), trials=1, seeds=(0, 0), out=tmp_path)
    outside = short_paper().with_set({"controller.law": "computed_torque", "controller.ct_kd": 5000.0})
    with pytest.raises(ValueError, match=r"`controller.ct_kd` = 5000 lies outside its search range \[10, 3000\]"):
        ss.tune("computed_torque", outside, trials=1, seeds=(0,), out=tmp_path)
    assert not (tmp_path / "computed_torque.toml").exists(), "nothing written"

    def cli(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "stereoservo", "tune", *args, "--out", str(tmp_path)],
            capture_output=True,
            text=True,
        )

    done = cli("--law", "pid")
    assert done.returncode == 2 and "unknown law `pid`" in done.stderr, done.stderr
    done = cli("--law", "kinematic", "--set", "controller.lambda=-1", "--duration", "3")
    assert done.returncode == 2 and "controller.lambda" in done.stderr, done.stderr
    done = cli("--law", "computed_torque", "--set", "controller.ct_kd=5000.0", "--duration", "3", "--set", "metrics.window=[2.0]")
    assert done.returncode == 2, done.stderr
    assert "`controller.ct_kd` = 5000 lies outside its search range [10, 3000]" in done.stderr, done.stderr
    done = cli("--law", "kinematic", "--trials", "2", "--seeds", "0", "--duration", "3", "--set", "metrics.window=[2.0]")
    assert done.returncode == 0, done.stderr
    assert "kinematic: best trial" in done.stdout
    assert (tmp_path / "kinematic.toml").exists() and (tmp_path / "kinematic_trials.csv").exists()


def test_the_comparison_judges_only_on_seeds_the_tuning_never_saw(tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "compare.py"), "--tune-seeds", "0,1,2", "--eval-seeds", "2-5",
         "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "seeds the tuning never saw" in done.stderr, done.stderr
    assert not any(tmp_path.iterdir()), "nothing tuned or written"
