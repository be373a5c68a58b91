"""stereoservo from Python: a thin layer over the Rust library.

Everything runs in Rust with the GIL released; bad input raises
``ValueError`` with the message the command line would print (exit code 2
there), any other failure ``RuntimeError``.

>>> import stereoservo as ss
>>> sc = ss.Scenario.load("paper").with_set({"duration": 2.0})
>>> result = ss.run(sc, measure="analytic")
>>> result.timeseries["F1_containment_error"][-1]   # m
"""

from __future__ import annotations

import concurrent.futures
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Tuple, Union

import numpy as np

from ._stereoservo import LAWS, EstimatorInput, Observation, Scenario, __version__, search_space
from . import _stereoservo as _core
from ._tune import DEFAULT_TORQUE_LIMIT_NM, DEFAULT_TORQUE_VARIATION_LIMIT_NM_PER_S, TuneResult, tune

if TYPE_CHECKING:
    import pandas as pd
    from numpy.typing import NDArray

    from ._stereoservo import _Controller, _Estimator, _TomlValue

__all__ = [
    "LAWS",
    "EstimatorInput",
    "Observation",
    "Scenario",
    "RunResult",
    "RenderResult",
    "SweepResult",
    "run",
    "render",
    "sweep",
    "search_space",
    "tune",
    "TuneResult",
    "DEFAULT_TORQUE_LIMIT_NM",
    "DEFAULT_TORQUE_VARIATION_LIMIT_NM_PER_S",
    "__version__",
]


@dataclass
class RunResult:
    """What a run gives back."""

    #: summary.json's content.
    summary: Dict[str, Any]
    #: timeseries.csv's columns, one float64 array each (NaN where the CSV
    #: has an empty cell).
    timeseries: Dict[str, NDArray[np.float64]]
    #: Every event, in order (summary.json's ``event_log``).
    events: List[Dict[str, Any]] = field(default_factory=list)

    def to_pandas(self) -> pd.DataFrame:
        """The time series as a ``pandas.DataFrame`` (pandas must be installed)."""
        import pandas as pd

        return pd.DataFrame(self.timeseries)


@dataclass
class RenderResult:
    """One rendered frame: ``images["F1_left"]`` is an H × W × 3 uint8 array
    (and ``"overview"``); ``features`` is features.json's content."""

    images: Dict[str, NDArray[np.uint8]]
    features: Dict[str, Any]


def _scenario(scenario: Union[Scenario, str]) -> Scenario:
    return Scenario.load(scenario) if isinstance(scenario, str) else scenario


def run(
    scenario: Union[Scenario, str] = "paper",
    measure: str = "rendered",
    duration: Optional[float] = None,
    seed: Optional[int] = None,
    out: Optional[Union[str, Path]] = None,
    force: bool = False,
    mcap: bool = True,
    image_every: int = 10,
    controller: Union[_Controller, Dict[str, _Controller], None] = None,
    live: Optional[int] = None,
    realtime: bool = False,
    estimator: Union[_Estimator, Dict[str, _Estimator], None] = None,
) -> RunResult:
    """Runs ``scenario`` closed-loop, as ``stereoservo run`` does.

    ``measure``: ``"rendered"`` (through pixels) or ``"analytic"``;
    ``duration``, ``seed``: ``--duration``, ``--seed``; ``out=None`` writes
    no files, a path writes the usual outputs there (``force`` replaces an
    earlier run's, ``mcap`` and ``image_every`` as on the command line).

    ``controller``: a callable, or a dict follower id → callable, run in
    place of the scenario's law. It is called every control step with an
    :class:`Observation` (``t, dt, follower, q, qdot, m, m_d, e,
    robot_jacobian, object_jacobian, target_velocity, M, C, G, new_frame``
    and the servo reference ``qdot_r, qddot_r, s``; the target's fields are
    ``None`` while the follower sees no neighbour) and returns τ, two
    floats (N·m). An exception in it stops the run and is raised again
    (``RuntimeError`` naming the follower and time, the original as its
    cause); a wrong shape or a NaN is a ``ValueError`` with the same details.

    ``estimator``: a callable, or a dict follower id → callable, that
    estimates every neighbour of the follower(s) in place of the scenario's
    estimator. It is called at every camera frame for each neighbour with
    an :class:`EstimatorInput` (``follower, neighbour, t`` — now —,
    ``measured``, and where measured ``capture_t``, ``position`` (world, m),
    ``covariance`` (3 × 3, m²) and ``observation`` (x1, x2, y, px)) and
    returns the neighbour's ``(position, velocity)`` in the world at ``t``
    (two sequences of 3 floats, m and m/s) or ``None`` (no estimate yet).
    An exception in it stops the run and is raised again (``RuntimeError``
    naming follower, neighbour and time); a wrong shape or a NaN is a
    ``ValueError`` with the same details.

    ``live=8765`` serves every channel of run.mcap over the Foxglove
    WebSocket protocol while the run goes (Foxglove → Open connection →
    ``ws://localhost:8765``; a port in use is a ``ValueError``);
    ``realtime=True`` paces the run to the wall clock.
    """
    sc = _scenario(scenario)
    sets: Dict[str, _TomlValue] = {}
    if duration is not None:
        sets["duration"] = float(duration)
    if seed is not None:
        sets["seed"] = int(seed)
    if sets:
        sc = sc.with_set(sets)
    summary_text, columns, table = _core.run(
        sc,
        measure=measure,
        out=None if out is None else str(out),
        force=force,
        mcap=mcap,
        image_every=image_every,
        controller=controller,
        live=live,
        realtime=realtime,
        estimator=estimator,
    )
    summary: Dict[str, Any] = json.loads(summary_text)
    timeseries = {name: np.ascontiguousarray(table[:, k]) for k, name in enumerate(columns)}
    return RunResult(summary=summary, timeseries=timeseries, events=summary.get("event_log", []))


def render(scenario: Union[Scenario, str] = "paper", t: float = 0.0) -> RenderResult:
    """Renders every follower's stereo pair and the overview at time ``t``
    of an analytic run, as ``stereoservo render`` does."""
    images, features = _core.render(_scenario(scenario), t=float(t))
    return RenderResult(images=dict(images), features=json.loads(features))


class SweepResult(list[Dict[str, Any]]):
    """What a sweep gives back: the list of its runs, one dict per row of
    sweep.csv (each varied key, ``seed``, ``status`` and the metrics), and
    ``summary``: one dict per grid point, the rows of sweep_summary.csv
    (each varied key, ``n``, and for every metric ``M`` ``M_mean``,
    ``M_std``, ``M_ci95_low``, ``M_ci95_high``: Student t over the seeds;
    NaN where a run of the point has no value).

    The cells come typed from the library, not parsed from CSV text: a
    varied key's value as ``vary`` gave it (an int, float or str; a bool or
    a list as its text in sweep.csv, ``"true"``, ``"[0.3, 0.15]"``),
    ``seed``, the counts (``lost_measurements``, ``path_crossings``,
    ``saturated_steps``) and ``n`` ints, every other number a float (NaN
    where the CSV's cell is empty), ``status`` and ``signal`` strings."""

    def __init__(self, rows: List[Dict[str, Any]], summary: List[Dict[str, Any]]) -> None:
        super().__init__(rows)
        #: One dict per grid point.
        self.summary = summary

    @property
    def rows(self) -> List[Dict[str, Any]]:
        """The runs, as a plain list."""
        return list(self)


def sweep(
    scenario: Union[Scenario, str],
    vary: Dict[str, List[Any]],
    seeds: int = 3,
    jobs: Optional[int] = None,
    measure: str = "rendered",
    duration: Optional[float] = None,
    executor: Optional[concurrent.futures.Executor] = None,
    out: Union[str, Path, None] = None,
    resume: bool = False,
    force: bool = False,
) -> SweepResult:
    """The scenario over the product of ``vary``'s axes (key → values, the
    first outermost) × ``seeds`` seeds, ``jobs`` runs at a time (default:
    the number of cores), as ``stereoservo sweep`` does: a
    :class:`SweepResult`, the list of runs (one dict per row of sweep.csv:
    each varied key, ``seed``, ``status`` and the metrics) with the
    statistics of each grid point over its seeds in ``.summary``.

    ``executor``: any :class:`concurrent.futures.Executor` to run the
    points on instead of this process's threads (``jobs`` is then the
    executor's): a ``ProcessPoolExecutor``, or
    ``distributed.Client(...).get_executor()`` for a Dask cluster
    (``pip install "./python[dask]"``). Each point is shipped as its
    scenario's TOML and comes back as its row: the same rows as a local
    sweep, in grid order.

    ``out``: a directory the sweep writes as the command line does
    (sweep.csv a row as each run arrives, sweep_spec.json, then
    sweep_summary.csv and sweep.png); ``resume=True`` goes on with the sweep
    there, running only the points it does not hold yet (other arguments
    are a ValueError naming what differs); ``force`` replaces an earlier
    sweep's files."""
    sc = _scenario(scenario)
    if duration is not None:
        sc = sc.with_set({"duration": float(duration)})
    axes = list(vary.items())
    if executor is None and out is None:
        rows, summary = _core.sweep(sc, axes, seeds=seeds, jobs=jobs, measure=measure)
        return SweepResult(rows, summary)
    points = _core.sweep_points(sc, axes, seeds=seeds, measure=measure)
    files: Optional[_core.SweepOutput] = None
    kept: List[Tuple[List[str], int]] = []
    if out is not None:
        files, kept = _core.SweepOutput.open(sc, axes, seeds, measure, Path(out), resume=resume, force=force)
    have = {(tuple(values), seed) for values, seed in kept}
    todo = [k for k, (values, seed, _, _) in enumerate(points) if (tuple(values), seed) not in have]
    own = executor is None
    # The runs release the GIL: threads run them in parallel.
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=jobs) if executor is None else executor
    try:
        futures = {pool.submit(_run_point, points[k][2], points[k][3], measure): k for k in todo}
        done: List[Optional[Tuple[List[str], int, str, float]]] = [None] * len(points)
        for future in concurrent.futures.as_completed(futures):
            k = futures[future]
            text, wall_s = future.result()
            done[k] = (points[k][0], points[k][1], text, wall_s)
            if files is not None:
                files.append(points[k][0], points[k][1], text, wall_s)
    finally:
        if own:
            pool.shutdown()
    if files is not None:
        rows, summary = files.finish()
    else:
        # Without files nothing was kept: every point has run.
        rows, summary = _core.sweep_tables(axes, [row for row in done if row is not None])
    return SweepResult(rows, summary)


def _run_point(toml: str, label: str, measure: str) -> Tuple[str, float]:
    """One point of a sweep where an executor runs it (a module-level
    function, so that process pools and Dask ship it by name): its
    one-row CSV and its wall time, s."""
    started = time.perf_counter()
    text = _core.run_point(toml, label, measure)
    return text, time.perf_counter() - started
