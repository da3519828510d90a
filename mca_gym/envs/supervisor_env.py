"""``MCA-LimitCycle-Supervisor-v0``: the policy picks which MCA controller runs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from mca_gym.controllers.attraction import lyapunov_attraction_command
from mca_gym.controllers.limit_cycle import (
    CLOCKWISE,
    COUNTER_CLOCKWISE,
    LimitCycleConfig,
    circle_radii,
    limit_cycle_command,
)
from mca_gym.controllers.mca import MCA
from mca_gym.controllers.memory import MCAMemory
from mca_gym.controllers.mode import Mode
from mca_gym.envs.limit_cycle_env import MCALimitCycleEnv
from mca_gym.metrics import ControllerTracker, EpisodeMetrics
from mca_gym.policies import mca_for
from mca_gym.robot import Pose, offset_point
from mca_gym.scenarios import Scenario


class MCALimitCycleSupervisorEnv(MCALimitCycleEnv):
    """The learned-supervisor task: same scenarios, observation, metrics and rewards, discrete action.

    ## Action Space
    ``Discrete(3)``: 0 runs the Lyapunov attraction to the goal, 1 the clockwise and 2 the
    counter-clockwise limit cycle around the avoided obstacle. The policy decides *when* to avoid
    and *in which direction*; the MCA supervisor's geometry decides *around what*:

    * the avoided obstacle and its limit-cycle radius are those of the MCA supervisor
      (``mca_gym.controllers.supervisor``, rules 3, 5 and 6) run on the same observations: its
      anticipation and cluster hand-over pick the obstacle, and R_c grows in the escape phase;
    * when that supervisor is itself in attraction (no obstacle is dangerous by its rules), an
      avoidance action turns around the nearest safety circle (smallest D - R_c) among the
      obstacles whose influence circle holds the robot, else the nearest overall, with fixed R_c.

    So the expert's own mode choices, taken as actions, drive exactly the expert's path. Controller
    parameters are the expert's defaults (``SupervisorConfig``).

    ## Observation
    As ``MCA-LimitCycle-v0`` plus three trailing entries: the one-hot controller of the last step
    (all zero after reset; ``previous_mode`` in ``mca_gym.observation_layout(env)``). The switch
    penalty depends on it, so without it the reward would not be a function of the observed state
    and the action, and a memoryless policy could not learn when staying in a mode pays.

    ## Rewards
    As ``MCA-LimitCycle-v0`` plus ``switch`` (``RewardConfig.switch``, default -0.25) each
    time the chosen controller differs from the previous step's.

    ## Info
    As ``MCA-LimitCycle-v0`` plus the facts of the controller the action ran (here the env runs
    the controllers, so they are its own): ``mode`` (int, the action), ``switches`` (int, its
    changes so far), ``lyapunov`` (float, V of that controller), ``avoided`` (int, scenario
    index of the obstacle turned around, -1 in attraction).

    ## Version History
    * v0: initial version (the previous controller is part of the observation; avoidance turns
      around the MCA supervisor's obstacle with its escape radius).
    """

    _observes_previous_mode = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._previous_mode_start = self.layout.slices["previous_mode"].start
        self.action_space = spaces.Discrete(3)
        self._mca = mca_for(self.config, self.layout)
        self._mca_memory = MCAMemory(1)
        self._controller = ControllerTracker()
        self._last_obs: np.ndarray | None = None
        self._facts: tuple[float, int] = (0.0, -1)

    def step(self, action: Any):
        if self._world is None:
            raise RuntimeError("call reset() before step()")
        mode = _to_mode(action)
        v, w, lyapunov, avoided = self._command(mode)
        self._facts = (lyapunov, avoided)
        switched = self._controller.step(mode, avoided)
        obs, terms, terminated = self._advance(v, w)
        terms["switch"] = self.config.reward.switch if switched else 0.0
        return obs, sum(terms.values()), terminated, False, self._info(terms)

    def episode_metrics(self, truncated: bool = False, controller: ControllerTracker | None = None) -> EpisodeMetrics:
        """DESIGN section 6 metrics of the current episode; by default with the switches of its own actions."""
        return self._tracker.metrics(self.optimal_length, truncated, controller or self._controller)

    def _command(self, mode: Mode) -> tuple[float, float, float, int]:
        """(v [m/s], w [rad/s], V, avoided scenario index or -1) of the controller ``mode``."""
        self._mca.act(self._mca_memory, np.zeros(1, dtype=np.int64), self.layout.decode(self._last_obs[None]))
        return mode_command(self._mca, self._mca_memory, 0, mode, self._world.pose, self.scenario)

    _reward_names = (*MCALimitCycleEnv._reward_names, "switch")

    def _render_mode_id(self) -> int:
        return self._controller.mode

    def _start_episode(self, scenario: Scenario) -> None:
        super()._start_episode(scenario)
        self._mca_memory = MCAMemory(1)
        self._controller = ControllerTracker()
        self._facts = (0.0, -1)

    def _observe(self, pose: tuple[float, float, float]) -> np.ndarray:
        obs = super()._observe(pose)  # the sensors leave the previous-mode entries at zero
        if self._controller.mode != Mode.UNKNOWN:
            obs[self._previous_mode_start + self._controller.mode] = 1.0
        self._last_obs = obs
        return obs

    def _info(self, terms: dict[str, float]) -> dict[str, Any]:
        info = super()._info(terms)
        info["mode"] = int(self._controller.mode)
        info["switches"] = self._controller.switches
        info["lyapunov"], info["avoided"] = self._facts
        return info


def mode_command(
    mca: MCA, memory: MCAMemory, i: int, mode: Mode, pose: Pose, scenario: Scenario
) -> tuple[float, float, float, int]:
    """The command of the controller ``mode`` in world i of the supervisor task (single or vector env).

    Call it after ``mca.act`` on the observation the action was chosen on: the MCA supervisor
    sees every observation whatever runs, so its obstacle memory, avoided obstacle and R_c stay
    current.

    Returns:
        (v [m/s], w [rad/s], V of that controller, scenario index of the avoided obstacle or -1).
    """
    v_max, w_max = mca.v_max, mca.w_max
    attraction, avoidance = mca.config.attraction, mca.config.limit_cycle
    if mode == Mode.ATTRACTION or not scenario.obstacles:
        v, w, lyapunov = lyapunov_attraction_command(pose, scenario.goal, v_max, w_max, attraction)
        return v, w, lyapunov, -1
    s = CLOCKWISE if mode == Mode.AVOID_CW else COUNTER_CLOCKWISE
    active = int(memory.active[i])
    if active >= 0:  # the MCA's obstacle and R_c, in its odometry frame
        ox, oy = memory.obstacles[i, active, :2].tolist()
        odometry = tuple(memory.pose[i].tolist())
        v, w, lyapunov = limit_cycle_command(odometry, (ox, oy), float(memory.r_c[i]), s, v_max, w_max, avoidance)
        return v, w, lyapunov, _scenario_index(scenario, ox, oy)
    j, r_c = _avoided_obstacle(scenario, pose, avoidance)
    ox, oy, _ = scenario.obstacles[j]
    v, w, lyapunov = limit_cycle_command(pose, (ox, oy), r_c, s, v_max, w_max, avoidance)
    return v, w, lyapunov, j


def _scenario_index(scenario: Scenario, ox: float, oy: float) -> int:
    """Index in the scenario of the obstacle at (ox, oy) of the odometry frame (the start pose's)."""
    x, y = offset_point(scenario.start, ox, oy)
    centres = scenario.obstacle_array[:, :2]
    return int(np.argmin(np.hypot(centres[:, 0] - x, centres[:, 1] - y)))


def _avoided_obstacle(scenario: Scenario, pose: Pose, avoidance: LimitCycleConfig) -> tuple[int, float]:
    """(index, R_c) of the obstacle the avoidance controllers turn around when the MCA is in attraction."""
    x, y, _ = pose
    best, best_key = 0, (True, math.inf)
    for j, (ox, oy, r) in enumerate(scenario.obstacles):
        r_c, r_i = circle_radii(r, scenario.robot_radius, avoidance)
        d = math.hypot(x - ox, y - oy)
        key = (d > r_i, d - r_c)  # inside the influence circle first, then nearest safety circle
        if key < best_key:
            best, best_key = j, key
    r_c, _ = circle_radii(scenario.obstacles[best][2], scenario.robot_radius, avoidance)
    return best, r_c


def _to_mode(action: Any) -> Mode:
    """Validated controller id; anything but 0, 1 or 2 raises ``ValueError`` naming the action."""
    values = np.asarray(action).reshape(-1)
    if values.size != 1 or values.dtype.kind not in "iuf":
        raise ValueError(f"action must be one controller id 0, 1 or 2, got {action!r}")
    value = values[0]
    if values.dtype.kind == "f" and not (np.isfinite(value) and float(value).is_integer()):
        raise ValueError(f"action must be a whole controller id 0, 1 or 2, got {action!r}")
    mode = int(value)
    if mode not in (Mode.ATTRACTION, Mode.AVOID_CW, Mode.AVOID_CCW):
        raise ValueError(f"action must be 0 (attraction), 1 (avoid cw) or 2 (avoid ccw), got {action!r}")
    return Mode(mode)
