"""``MCA-LimitCycle-Supervisor-v0``: the policy picks which MCA controller runs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from mca_gym.controllers.attraction import lyapunov_attraction_command
from mca_gym.controllers.limit_cycle import CLOCKWISE, COUNTER_CLOCKWISE, circle_radii, limit_cycle_command
from mca_gym.controllers.mca import MCA, MCAMemory
from mca_gym.controllers.mode import Mode
from mca_gym.envs.limit_cycle_env import MCALimitCycleEnv
from mca_gym.metrics import ControllerTracker, EpisodeMetrics
from mca_gym.robot import offset_point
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
        self._mca = MCA(self.config, self.layout)
        self._attraction = self._mca.config.attraction
        self._avoidance = self._mca.config.limit_cycle
        self._mca_memory = MCAMemory()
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
        robot = self.config.robot
        pose = self._world.pose
        # the MCA supervisor sees every step, whatever runs, so its obstacle memory stays current
        self._mca.act(self._mca_memory, self.layout.decode(self._last_obs))
        if mode == Mode.ATTRACTION or not self.scenario.obstacles:
            v, w, lyapunov = lyapunov_attraction_command(
                pose, self.scenario.goal, robot.v_max, robot.w_max, self._attraction
            )
            return v, w, lyapunov, -1
        s = CLOCKWISE if mode == Mode.AVOID_CW else COUNTER_CLOCKWISE
        mca = self._mca_memory.supervisor
        if mca.active is not None:  # the MCA's obstacle and R_c, in its odometry frame
            ox, oy, _ = mca.obstacles[mca.active]
            v, w, lyapunov = limit_cycle_command(
                self._mca_memory.pose, (ox, oy), mca.r_c, s, robot.v_max, robot.w_max, self._avoidance
            )
            return v, w, lyapunov, self._scenario_index(ox, oy)
        j, r_c = self._avoided_obstacle(pose)
        ox, oy, _ = self.scenario.obstacles[j]
        v, w, lyapunov = limit_cycle_command(pose, (ox, oy), r_c, s, robot.v_max, robot.w_max, self._avoidance)
        return v, w, lyapunov, j

    _reward_names = (*MCALimitCycleEnv._reward_names, "switch")

    def _render_mode_id(self) -> int:
        return self._controller.mode

    def _start_episode(self, scenario: Scenario) -> None:
        super()._start_episode(scenario)
        self._mca_memory = MCAMemory()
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

    def _scenario_index(self, ox: float, oy: float) -> int:
        """Index in the scenario of the obstacle at (ox, oy) of the odometry frame (the start pose's)."""
        x, y = offset_point(self.scenario.start, ox, oy)
        centres = self.scenario.obstacle_array[:, :2]
        return int(np.argmin(np.hypot(centres[:, 0] - x, centres[:, 1] - y)))

    def _avoided_obstacle(self, pose: tuple[float, float, float]) -> tuple[int, float]:
        """(index, R_c) of the obstacle the avoidance controllers turn around."""
        x, y, _ = pose
        best, best_key = 0, (True, math.inf)
        for j, (ox, oy, r) in enumerate(self.scenario.obstacles):
            r_c, r_i = circle_radii(r, self.scenario.robot_radius, self._avoidance)
            d = math.hypot(x - ox, y - oy)
            key = (d > r_i, d - r_c)  # inside the influence circle first, then nearest safety circle
            if key < best_key:
                best, best_key = j, key
        r_c, _ = circle_radii(self.scenario.obstacles[best][2], self.scenario.robot_radius, self._avoidance)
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
