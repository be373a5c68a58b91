"""A Gymnasium environment: one follower of a scenario driven by an agent.

``ContainmentEnv(scenario="paper", follower="F1", measure="analytic")``,
registered as ``stereoservo/Containment-v0`` when this module is imported
(``pip install ./python[gym]`` installs gymnasium). The other followers
run their scenario's law; the episode is the scenario's run, one control
step (``dt``, 1 ms in ``paper``) per ``step``.

- **action**: the follower's joint torque τ (N·m), ``Box(-limit, limit,
  (2,))`` with ``limit`` the scenario's ``plant.torque_limit`` or
  ``DEFAULT_TORQUE_LIMIT`` (the paper's law peaks at 36–121 N·m).
- **observation**: ``[e_x1, e_y, e_sigma, sigma, q1, q2, dq1, dq2]``
  (float64): the image error e = m_d − m of the follower's target point
  (px), its disparity σ (px), the joint angles (rad) and rates (rad/s);
  e and σ are 0 while the follower sees none of its neighbours.
- **reward**: ``−(‖e‖ / E_SCALE)² − EFFORT_WEIGHT (‖τ‖ / limit)²``.
- **termination**: the run fails (a non-finite state) or a joint rate
  passes ``MAX_JOINT_RATE``; **truncation**: the scenario's duration.
- ``reset(seed=…)`` runs the scenario with that seed: the same seed gives
  the same episode under the same actions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, Optional, SupportsFloat, Tuple, Union

import gymnasium
import numpy as np
from gymnasium import spaces

from . import Scenario
from . import _stereoservo as _core

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from ._stereoservo import _State

DEFAULT_TORQUE_LIMIT = 200.0  # N·m
E_SCALE = 100.0  # px
EFFORT_WEIGHT = 0.01
MAX_JOINT_RATE = 100.0  # rad/s


class ContainmentEnv(gymnasium.Env["NDArray[np.float64]", "NDArray[np.float64]"]):
    metadata: Dict[str, Any] = {"render_modes": []}

    def __init__(
        self, scenario: Union[Scenario, str] = "paper", follower: str = "F1", measure: str = "analytic"
    ) -> None:
        self.scenario = Scenario.load(scenario) if isinstance(scenario, str) else scenario
        if follower not in self.scenario.followers:
            raise ValueError(f"no follower `{follower}` (followers: {', '.join(self.scenario.followers)})")
        _core.check_measure(measure)
        self.follower, self.measure = follower, measure
        self.limit = float(self.scenario.torque_limit or DEFAULT_TORQUE_LIMIT)
        self.action_space = spaces.Box(-self.limit, self.limit, shape=(2,), dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(8,), dtype=np.float64)
        self._episode: Optional[_core.Episode] = None
        self._state: _State

    @staticmethod
    def _observation(state: _State) -> NDArray[np.float64]:
        _, e, sigma, q, qdot, _ = state
        return np.array([*e, sigma, *q, *qdot], dtype=np.float64)

    def _info(self, state: _State) -> Dict[str, Any]:
        t, *_, sees = state
        return {"t": t, "sees_target": sees}

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[NDArray[np.float64], Dict[str, Any]]:
        super().reset(seed=seed)
        self.close()
        scenario = self.scenario if seed is None else self.scenario.with_set({"seed": int(seed)})
        self._episode, state = _core.Episode.start(scenario, self.follower, self.measure)
        self._state = state
        return self._observation(state), self._info(state)

    def step(
        self, action: NDArray[np.float64]
    ) -> Tuple[NDArray[np.float64], SupportsFloat, bool, bool, Dict[str, Any]]:
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        tau = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -self.limit, self.limit)
        state = self._episode.step([float(tau[0]), float(tau[1])])
        if state is None:
            ended = self._episode.ended
            obs = self._observation(self._state)
            return obs, 0.0, ended != "ok", ended == "ok", {"t": self._state[0], "ended": ended}
        self._state = state
        obs = self._observation(state)
        e = obs[:3]
        reward = -float(np.dot(e, e)) / E_SCALE**2 - EFFORT_WEIGHT * float(np.dot(tau, tau)) / self.limit**2
        terminated = bool(np.any(np.abs(obs[6:]) > MAX_JOINT_RATE))
        return obs, reward, terminated, False, self._info(state)

    def close(self) -> None:
        if self._episode is not None:
            self._episode.close()
            self._episode = None


gymnasium.register(id="stereoservo/Containment-v0", entry_point="stereoservo.gym:ContainmentEnv")
