"""Baselines tuned by one rule: any law's gains found by the same search,
objective and torque budget (``pip install "./python[tune]"``).

``python -m stereoservo tune --law computed_torque --scenario paper
--duration 62 --trials 60 --seeds 0,1,2 --storage sqlite:///tune.db --out
tuned/``, or :func:`tune` from Python.

- **Search space**: the law's gains, each log-uniform over the range the
  library declares beside the gains (``stereoservo.search_space(law)``, the
  Rust ``Law::search_space``; not retyped here; docs/scenario.md, *Tuning
  ranges*). The scenario's own gains are the study's first trial, so a
  tuning ends no worse than they are; a scenario whose gain lies outside
  its range is refused.
- **Objective**: ``max_steady_containment_rms_m`` (the worst follower's RMS
  true containment error over the scenario's ``[metrics] window``), mean
  over the seeds; minimised by Optuna's TPE sampler. A run that fails (a
  non-finite state, a law that fails) scores :data:`FAILED_SCORE_M`, and
  so does a seed whose error is larger: a follower a metre off has left
  the task, and one diverging seed should not outweigh the others by more.
- **Constraints**, the same for every law: ``plant.torque_limit`` =
  ``torque_limit`` (N·m; the actuators saturate there, the plant gets the
  limited torque), and the torque's variation — Σ over steps and joints of
  ``|τ(k) − τ(k − 1)|``, its worst follower's per second of run (N·m/s),
  largest over the seeds — at most ``torque_variation_limit``: a trial
  above it chatters and is infeasible (Optuna's constrained TPE), never
  the best.
- **Storage**: an Optuna RDB URL (``sqlite:///tune.db``, or a server
  database on a cluster) makes the study resumable and shareable: rerun
  the same command after a kill and it goes on to ``trials`` in all;
  start it in several processes or machines on one URL and they share the
  work. A trial whose process died is failed after its heartbeat stops
  (:data:`HEARTBEAT_S`) and run again once. A study remembers what it was
  made with (law, scenario, seeds, measure, limits); asking it for
  something else is a ``ValueError`` naming what differs.
- **Outputs** in ``out`` (rewritten after every trial, atomically):
  ``<law>.toml``, the whole scenario with the best feasible gains set
  (``stereoservo run --scenario tuned/<law>.toml``; its header lists them
  as ``--set`` flags), and ``<law>_trials.csv``, every trial: its number,
  state, score, feasibility, gains, each seed's score, worst peak torque
  and torque variation and saturated steps.
"""

from __future__ import annotations

import concurrent.futures
import csv
import hashlib
import io
import json
import math
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence, Tuple, Union

from . import _stereoservo as _core
from ._stereoservo import Scenario

if TYPE_CHECKING:
    import optuna

__all__ = [
    "FAILED_SCORE_M",
    "DEFAULT_TORQUE_LIMIT_NM",
    "DEFAULT_TORQUE_VARIATION_LIMIT_NM_PER_S",
    "HEARTBEAT_S",
    "TuneResult",
    "tune",
]

#: The score of a failed run, and the most one seed's error counts for, m.
FAILED_SCORE_M = 1.0

#: The torque budget every law is tuned with (``plant.torque_limit``), N·m.
DEFAULT_TORQUE_LIMIT_NM = 200.0

#: The most torque variation per second a feasible trial shows (its worst
#: follower's), N·m/s. Measured (analytic `paper`, 62 s, 200 N·m limit):
#: the paper's law 29 N·m/s noise-free and 343 at 1 px of jitter;
#: `computed_torque` 200 at its default K_d = 1000, 437 at 1500, and 1971
#: at 2000, where s's decay alternates in sign every step (chattering;
#: 3000 diverges): 1000 is 3× the paper law's under noise and refuses that.
DEFAULT_TORQUE_VARIATION_LIMIT_NM_PER_S = 1000.0

#: How often a running trial tells the storage it is alive, s; a trial
#: silent for twice this is failed and run again once.
HEARTBEAT_S = 30

#: How often opening a storage is tried before its error is the user's.
STORAGE_ATTEMPTS = 5

_FORMAT = 1


def _space(law: str) -> Dict[str, Tuple[float, float]]:
    """``search_space(law)`` (declared in the library beside the gains) as
    ``--set`` key → (low, high); an unknown law is a ``ValueError``."""
    return {key: (low, high) for key, low, high in _core.search_space(law)}


@dataclass
class TuneResult:
    """What a tuning gives back."""

    law: str
    study_name: str
    #: The best feasible trial's number and its score (mean over the
    #: seeds of ``max_steady_containment_rms_m``, m); ``None`` while no
    #: trial is feasible.
    best_trial: Optional[int]
    best_value_m: Optional[float]
    #: Its gains, ``--set`` key → value.
    best_gains: Dict[str, float]
    #: Every key the tuned scenario sets beyond the study's scenario: the
    #: law, the torque limit and the gains.
    sets: Dict[str, Union[str, float]]
    #: The files written: the tuned scenario and the trials' table.
    toml_path: Path
    trials_csv_path: Path
    #: The trials' table's rows.
    trials: List[Dict[str, Any]] = field(default_factory=list)


@dataclass
class _Evaluation:
    scores_m: List[float]
    failures: List[str]
    peak_torque_nm: float
    torque_variation_nm_per_s: float
    saturated_steps: int

    @property
    def value(self) -> float:
        return sum(self.scores_m) / len(self.scores_m)


def _evaluate(base: Scenario, seeds: Sequence[int], measure: str, jobs: int) -> _Evaluation:
    """Every seed's run of ``base``: its score, and the torque it took."""

    def one(seed: int) -> Dict[str, Any]:
        sc = base.with_set({"seed": seed})
        try:
            text, _, _ = _core.run(sc, measure=measure, out=None, mcap=False)
        except RuntimeError as e:
            return {"failed": f"seed {seed}: {e}"}
        summary: Dict[str, Any] = json.loads(text)
        return summary

    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        summaries = list(pool.map(one, seeds))
    scores: List[float] = []
    failures: List[str] = []
    peak = 0.0
    variation = 0.0
    saturated = 0
    for seed, s in zip(seeds, summaries):
        if "failed" in s:
            failures.append(str(s["failed"]))
            scores.append(FAILED_SCORE_M)
            continue
        # `tune` refused a window the runs do not reach, so a run has a
        # score; a non-finite or runaway one counts as failed.
        score = float(s["max_steady_containment_rms_m"])
        if not math.isfinite(score) or score > FAILED_SCORE_M:
            score = FAILED_SCORE_M
        scores.append(score)
        peak = max(peak, float(s["max_peak_torque_nm"]))
        duration = float(s["ended_at_s"]) or 1.0
        variation = max(variation, max(float(f["torque_variation_nm"]) for f in s["followers"]) / duration)
        saturated += int(s["saturated_steps"])
    return _Evaluation(scores, failures, peak, variation, saturated)


def _identity(
    law: str, sc: Scenario, seeds: Sequence[int], measure: str, torque_limit: float, variation_limit: float
) -> Dict[str, Any]:
    """What a study is made with: a study asked for anything else refuses."""
    return {
        "format": _FORMAT,
        "law": law,
        "scenario_sha256": hashlib.sha256(sc.to_toml().encode()).hexdigest(),
        "seeds": list(seeds),
        "measure": measure,
        "torque_limit_nm": torque_limit,
        "torque_variation_limit_nm_per_s": variation_limit,
        "search_space": {k: list(v) for k, v in _space(law).items()},
    }


def _check_identity(study: optuna.Study, wanted: Dict[str, Any], storage: str) -> None:
    have = study.user_attrs.get("identity")
    if have is None:
        if study.trials:
            raise ValueError(
                f"study `{study.study_name}` in {storage} was not made by stereoservo tune: name another with study_name"
            )
        study.set_user_attr("identity", wanted)
        return
    differ = [
        f"{k}: {have.get(k)!r} there, {wanted[k]!r} now" if k != "scenario_sha256" else "the scenario (its TOML) differs"
        for k in wanted
        if have.get(k) != wanted[k]
    ]
    if differ:
        raise ValueError(
            f"study `{study.study_name}` in {storage} was made with other settings ({'; '.join(differ)}): "
            "run it as it was made, or name a new study (--study-name)"
        )


def _rows(study: optuna.Study, keys: Sequence[str], seeds: Sequence[int]) -> List[Dict[str, Any]]:
    rows = []
    for t in study.trials:
        a = t.user_attrs
        row: Dict[str, Any] = {
            "trial": t.number,
            "state": t.state.name.lower(),
            "score_m": t.value if t.value is not None else math.nan,
            "feasible": a.get("feasible", ""),
        }
        for k in keys:
            row[k] = t.params.get(k, math.nan)
        scores = a.get("scores_m", [math.nan] * len(seeds))
        for seed, v in zip(seeds, scores):
            row[f"seed_{seed}_m"] = v
        row["failed_runs"] = len(a.get("failures", []))
        row["max_peak_torque_nm"] = a.get("peak_torque_nm", math.nan)
        row["max_torque_variation_nm_per_s"] = a.get("torque_variation_nm_per_s", math.nan)
        row["saturated_steps"] = a.get("saturated_steps", "")
        rows.append(row)
    return rows


def _best(study: optuna.Study) -> Optional[optuna.trial.FrozenTrial]:
    import optuna

    done = [
        t
        for t in study.trials
        if t.state == optuna.trial.TrialState.COMPLETE and t.user_attrs.get("feasible") and t.value is not None
    ]
    return min(done, key=lambda t: (t.value, t.number)) if done else None


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _literal(v: Union[str, float]) -> str:
    return json.dumps(v) if isinstance(v, str) else repr(float(v))


def _write_outputs(
    study: optuna.Study,
    law: str,
    sc: Scenario,
    keys: Sequence[str],
    seeds: Sequence[int],
    torque_limit: float,
    command: str,
    out: Path,
) -> TuneResult:
    rows = _rows(study, keys, seeds)
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    else:
        buf.write(",".join(["trial", "state", "score_m", "feasible", *keys]) + "\n")
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / f"{law}_trials.csv"
    _write_atomic(csv_path, buf.getvalue())
    best = _best(study)
    gains = {k: float(best.params[k]) for k in keys} if best is not None else dict(sc.gains(law))
    sets: Dict[str, Union[str, float]] = {"controller.law": law, "plant.torque_limit": torque_limit, **gains}
    tuned = sc.with_set(dict(sets))
    header = [f"# `{law}` tuned by: {command}"]
    best_value = None if best is None else best.value
    if best is not None and best_value is not None:
        header.append(
            f"# best feasible trial {best.number} of {len(study.trials)}: mean over seeds "
            f"{', '.join(map(str, seeds))} of max_steady_containment_rms_m = {best_value * 1e3:.4f} mm"
        )
    else:
        header.append(f"# no feasible trial yet (of {len(study.trials)}): the scenario's own gains")
    header.append("# the same as the study's scenario with")
    header += [f"#   --set {k}={_literal(v)}" for k, v in sets.items()]
    toml_path = out / f"{law}.toml"
    _write_atomic(toml_path, "\n".join(header) + "\n\n" + tuned.to_toml())
    return TuneResult(
        law=law,
        study_name=study.study_name,
        best_trial=None if best is None else best.number,
        best_value_m=best_value,
        best_gains=gains,
        sets=sets,
        toml_path=toml_path,
        trials_csv_path=csv_path,
        trials=rows,
    )


def _open_storage(url: str) -> optuna.storages.BaseStorage:
    """The RDB storage at `url`, with heartbeats, a dead process's trial
    run again once. Processes that open one new database at the same
    moment race to create its tables (Optuna's schema migration: one
    fails on a unique constraint), so a failure is tried again a few times
    before it is taken for a bad URL."""
    import optuna

    # Optuna 4.9 renamed the callback that reruns a trial whose process
    # died; the heartbeat is "experimental" in every version.
    for attempt in range(STORAGE_ATTEMPTS):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                retry: Dict[str, Any] = (
                    {"heartbeat_stale_trial_callback": optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=1)}
                    if hasattr(optuna.storages, "RetryHeartbeatStaleTrialCallback")
                    else {"failed_trial_callback": optuna.storages.RetryFailedTrialCallback(max_retry=1)}
                )
                storage: optuna.storages.BaseStorage = optuna.storages.RDBStorage(
                    url, heartbeat_interval=HEARTBEAT_S, grace_period=2 * HEARTBEAT_S, **retry
                )
                return storage
        except Exception as e:  # the URL's scheme, driver or path; or the race
            if attempt + 1 == STORAGE_ATTEMPTS:
                raise ValueError(f"storage {url!r}: {e}") from e
            time.sleep(0.2 * (attempt + 1))
    raise AssertionError("unreachable")


def tune(
    law: str,
    scenario: Union[Scenario, str] = "paper",
    sets: Optional[Dict[str, Any]] = None,
    trials: int = 60,
    seeds: Sequence[int] = (0, 1, 2),
    storage: Optional[str] = None,
    out: Union[str, Path] = "tuned",
    measure: str = "analytic",
    duration: Optional[float] = None,
    torque_limit: float = DEFAULT_TORQUE_LIMIT_NM,
    torque_variation_limit: float = DEFAULT_TORQUE_VARIATION_LIMIT_NM_PER_S,
    study_name: Optional[str] = None,
    jobs: Optional[int] = None,
    sampler_seed: Optional[int] = None,
    command: Optional[str] = None,
) -> TuneResult:
    """Tunes ``law``'s gains on ``scenario`` (with ``sets`` applied, and
    ``duration`` if given) over ``seeds``, until the study holds ``trials``
    complete trials (module docs: search space, objective, constraints).

    ``storage``: an Optuna RDB URL (``"sqlite:///tune.db"``) to keep the
    study in, resumable and shared by every process given the same URL and
    ``study_name`` (default: the law's name); ``None`` keeps it in memory.
    ``jobs``: the seeds' runs at a time (default: one per seed, at most the
    cores). ``measure``: ``"analytic"`` (default) or ``"rendered"``.
    ``sampler_seed`` seeds the TPE sampler, offset by the trials the
    study already holds, so that one process on a new study repeats itself
    and a resumed one draws anew (default ``None``: fresh randomness, which
    several processes sharing a study need, or each its own seed). ``command`` is what the outputs' header says
    made them (default: this call).

    Returns a :class:`TuneResult`; writes ``out/<law>.toml`` and
    ``out/<law>_trials.csv`` after every trial. Bad input (an unknown law
    or key, a window the runs do not reach, a study made otherwise) is a
    ``ValueError``."""
    try:
        import optuna
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError('stereoservo.tune needs Optuna: pip install "./python[tune]"') from e
    space = _space(law)
    _core.check_measure(measure)
    if trials < 1:
        raise ValueError(f"trials must be at least 1, got {trials}")
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and at least one, got {seeds}")
    if not (torque_limit > 0 and math.isfinite(torque_limit)):
        raise ValueError(f"torque_limit must be a positive number of N·m, got {torque_limit}")
    if not (torque_variation_limit > 0):
        raise ValueError(f"torque_variation_limit must be positive (N·m/s), got {torque_variation_limit}")
    sc = Scenario.load(scenario) if isinstance(scenario, str) else scenario
    if sets:
        sc = sc.with_set(sets)
    if duration is not None:
        sc = sc.with_set({"duration": float(duration)})
    base = sc.with_set({"controller.law": law, "plant.torque_limit": float(torque_limit)})
    t0, t1 = base.metrics_window
    if t1 <= t0:
        raise ValueError(
            f"the scenario's metrics window [{t0:g}, {t1:g}] s holds nothing of a {base.duration:g} s run, "
            "so there is nothing to score: give a longer duration (paper: --duration 62 judges a whole "
            "period of its leaders) or set metrics.window"
        )
    own = dict(base.gains(law))
    outside = [
        f"`{k}` = {own[k]:g} lies outside its search range [{lo:g}, {hi:g}]"
        for k, (lo, hi) in space.items()
        if not lo <= own[k] <= hi
    ]
    if outside:
        raise ValueError(
            "; ".join(outside) + " (docs/scenario.md, *Tuning ranges*): a tuning starts from the scenario's gains"
        )
    jobs = jobs or min(len(seeds), os.cpu_count() or 1)
    name = study_name or law
    command = command or (
        f"stereoservo.tune({law!r}, trials={trials}, seeds={seeds}, measure={measure!r}, "
        f"torque_limit={torque_limit:g}, torque_variation_limit={torque_variation_limit:g})"
    )

    rdb: Union[str, optuna.storages.BaseStorage, None] = None
    if storage is not None:
        # Optuna 4.9 renamed the callback that reruns a trial whose
        # process died; the heartbeat is "experimental" in every version.
        rdb = _open_storage(storage)

    # Optuna 5 takes a trial's constraints from the trial itself
    # (`Trial.set_constraint`) and deprecates the sampler's
    # `constraints_func`, which older ones need.
    native_constraints = hasattr(optuna.trial.Trial, "set_constraint")

    def constraints(t: optuna.trial.FrozenTrial) -> Sequence[float]:
        return [float(t.user_attrs.get("constraint", 1.0))]

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    # A resumed study's sampler must not draw again what an earlier
    # process with the same seed drew: the seed goes on by the trials held.
    held = len(
        optuna.create_study(storage=rdb, study_name=name, direction="minimize", load_if_exists=True).trials
    )
    seed = None if sampler_seed is None else sampler_seed + held
    sampler = (
        optuna.samplers.TPESampler(seed=seed)
        if native_constraints
        else optuna.samplers.TPESampler(seed=seed, constraints_func=constraints)
    )
    study = optuna.create_study(
        storage=rdb, sampler=sampler, study_name=name, direction="minimize", load_if_exists=True
    )
    _check_identity(study, _identity(law, sc, seeds, measure, torque_limit, torque_variation_limit), storage or "memory")
    keys = list(space)
    if not study.trials:
        study.enqueue_trial(own)

    def objective(trial: optuna.Trial) -> float:
        gains: Dict[str, Any] = {k: trial.suggest_float(k, lo, hi, log=True) for k, (lo, hi) in space.items()}
        ev = _evaluate(base.with_set(gains), seeds, measure, jobs)
        over = ev.torque_variation_nm_per_s - torque_variation_limit
        trial.set_user_attr("scores_m", ev.scores_m)
        trial.set_user_attr("failures", ev.failures)
        trial.set_user_attr("peak_torque_nm", ev.peak_torque_nm)
        trial.set_user_attr("torque_variation_nm_per_s", ev.torque_variation_nm_per_s)
        trial.set_user_attr("saturated_steps", ev.saturated_steps)
        trial.set_user_attr("constraint", over)
        if native_constraints:
            trial.set_constraint("torque_variation", over)
        trial.set_user_attr("feasible", over <= 0 and not ev.failures)
        return ev.value

    def write(study: optuna.Study) -> TuneResult:
        return _write_outputs(study, law, sc, keys, seeds, torque_limit, command, Path(out))

    def after_trial(study: optuna.Study, _: optuna.trial.FrozenTrial) -> None:
        write(study)

    complete = (optuna.trial.TrialState.COMPLETE,)
    remaining = trials - len(study.get_trials(deepcopy=False, states=complete))
    if remaining > 0:
        study.optimize(
            objective,
            n_trials=remaining,
            callbacks=[optuna.study.MaxTrialsCallback(trials, states=complete), after_trial],
        )
    return write(study)
