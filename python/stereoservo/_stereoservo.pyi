"""Types of ``stereoservo._stereoservo``, the compiled module (python/src/lib.rs).

python/tests/test_stubs.py holds this file against the module: every public
name of the module and of its classes is declared here, and every name
declared here exists there. The ``_``-prefixed aliases exist only here.
"""

import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union, final

import numpy as np
from numpy.typing import NDArray

__version__: str

#: The built-in control laws' names (`controller.law`).
LAWS: Tuple[str, ...]

#: A value ``Scenario.with_set`` and ``vary`` take: what becomes a TOML
#: literal (a list or tuple becomes an array).
_TomlValue = Union[bool, int, float, str, List["_TomlValue"], Tuple["_TomlValue", ...]]

#: A sweep's axes: (dotted key, its values), the first outermost.
_Vary = Sequence[Tuple[str, Sequence[_TomlValue]]]

#: A cell of a sweep's row: an axis's value (an int, float or str as
#: ``vary`` gave it; a bool or list as its text), the seed, a count or
#: ``n`` (int), a measure (float), the status or signal (str); NaN where
#: a number is missing (the CSV's empty cell).
_SweepCell = Union[int, float, str]

#: One row of sweep.csv or sweep_summary.csv, its columns in order.
_SweepRow = Dict[str, _SweepCell]

#: The rows of sweep.csv and of sweep_summary.csv.
_SweepTables = Tuple[List[_SweepRow], List[_SweepRow]]

#: A point of a sweep: its values as sweep.csv holds them and its seed.
_PointKey = Tuple[List[str], int]

#: Floats as a controller or an estimator may return them.
_Floats = Union[Sequence[float], NDArray[np.floating[Any]]]

#: A Python law: an Observation in, τ (2 floats, N·m) out.
_Controller = Callable[["Observation"], _Floats]

#: A Python estimator: an EstimatorInput in, the neighbour's (position,
#: velocity) in the world (3 floats each, m and m/s) or None out.
_Estimator = Callable[["EstimatorInput"], Optional[Tuple[_Floats, _Floats]]]

#: An episode's state: (t, e (3, px), σ (px), q (2, rad), q̇ (2, rad/s),
#: whether a target point is known).
_State = Tuple[float, List[float], float, List[float], List[float], bool]

_Path = Union[str, os.PathLike[str]]

@final
class Scenario:
    """A validated scenario (immutable: ``with_set`` gives a new one)."""

    @staticmethod
    def load(spec: str) -> Scenario: ...
    @staticmethod
    def from_toml(text: str, name: str = "<python>") -> Scenario: ...
    def with_set(self, sets: Dict[str, _TomlValue]) -> Scenario: ...
    def with_set_args(self, args: List[str]) -> Scenario: ...
    def gains(self, law: str) -> List[Tuple[str, float]]: ...
    def to_toml(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def duration(self) -> float: ...
    @property
    def seed(self) -> int: ...
    @property
    def followers(self) -> List[str]: ...
    @property
    def torque_limit(self) -> Optional[float]: ...
    @property
    def metrics_window(self) -> Tuple[float, float]: ...
    @property
    def leaders(self) -> List[str]: ...

@final
class Observation:
    """What a Python controller is handed at every control step."""

    @property
    def t(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def follower(self) -> str: ...
    @property
    def q(self) -> NDArray[np.float64]: ...
    @property
    def qdot(self) -> NDArray[np.float64]: ...
    @property
    def m(self) -> Optional[NDArray[np.float64]]: ...
    @property
    def e(self) -> Optional[NDArray[np.float64]]: ...
    @property
    def robot_jacobian(self) -> Optional[NDArray[np.float64]]: ...
    @property
    def object_jacobian(self) -> Optional[NDArray[np.float64]]: ...
    @property
    def target_velocity(self) -> Optional[NDArray[np.float64]]: ...
    @property
    def m_d(self) -> NDArray[np.float64]: ...
    @property
    def M(self) -> NDArray[np.float64]: ...
    @property
    def C(self) -> NDArray[np.float64]: ...
    @property
    def G(self) -> NDArray[np.float64]: ...
    @property
    def new_frame(self) -> bool: ...
    @property
    def qdot_r(self) -> NDArray[np.float64]: ...
    @property
    def qddot_r(self) -> NDArray[np.float64]: ...
    @property
    def s(self) -> NDArray[np.float64]: ...

@final
class EstimatorInput:
    """What a Python estimator is handed at every camera frame for one
    neighbour."""

    @property
    def follower(self) -> str: ...
    @property
    def neighbour(self) -> str: ...
    @property
    def t(self) -> float: ...
    @property
    def measured(self) -> bool: ...
    @property
    def capture_t(self) -> Optional[float]: ...
    @property
    def position(self) -> Optional[NDArray[np.float64]]: ...
    @property
    def covariance(self) -> Optional[NDArray[np.float64]]: ...
    @property
    def observation(self) -> Optional[NDArray[np.float64]]: ...

@final
class Episode:
    """One episode of the Gymnasium environment."""

    @staticmethod
    def start(scenario: Scenario, follower: str, measure: str) -> Tuple[Episode, _State]: ...
    def step(self, tau: Sequence[float]) -> Optional[_State]: ...
    @property
    def ended(self) -> Optional[str]: ...
    def close(self) -> None: ...

@final
class SweepOutput:
    """A sweep's files in an output directory, for rows run on an executor."""

    @staticmethod
    def open(
        scenario: Scenario,
        vary: _Vary,
        seeds: int,
        measure: str,
        out: _Path,
        resume: bool = False,
        force: bool = False,
    ) -> Tuple[SweepOutput, List[_PointKey]]: ...
    def append(self, values: Sequence[str], seed: int, text: str, wall_s: float) -> None: ...
    def finish(self) -> _SweepTables: ...

def run(
    scenario: Scenario,
    measure: str = "rendered",
    out: Optional[_Path] = None,
    force: bool = False,
    mcap: bool = True,
    image_every: int = 10,
    controller: Union[_Controller, Dict[str, _Controller], None] = None,
    live: Optional[int] = None,
    realtime: bool = False,
    estimator: Union[_Estimator, Dict[str, _Estimator], None] = None,
) -> Tuple[str, List[str], NDArray[np.float64]]: ...
def check_measure(measure: str) -> None: ...
def search_space(law: str) -> List[Tuple[str, float, float]]: ...
def render(scenario: Scenario, t: float = 0.0) -> Tuple[List[Tuple[str, NDArray[np.uint8]]], str]: ...
def sweep(
    scenario: Scenario,
    vary: _Vary,
    seeds: int = 3,
    jobs: Optional[int] = None,
    measure: str = "rendered",
) -> _SweepTables: ...
def sweep_points(
    scenario: Scenario,
    vary: _Vary,
    seeds: int = 3,
    measure: str = "rendered",
) -> List[Tuple[List[str], int, str, str]]: ...
def run_point(toml: str, label: str, measure: str) -> str: ...
def sweep_tables(vary: _Vary, rows: Sequence[Tuple[Sequence[str], int, str, float]]) -> _SweepTables: ...
