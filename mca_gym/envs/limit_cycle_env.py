"""``MCA-LimitCycle-v0``: a unicycle robot drives to a goal among circular obstacles."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mca_gym import validation as check
from mca_gym.actions import to_command
from mca_gym.config import EnvConfig, make_env_config
from mca_gym.controllers.mode import Mode
from mca_gym.metrics import ControllerTracker, EpisodeMetrics, EpisodeTracker
from mca_gym.randomization import check_generation, draw_scenario
from mca_gym.rewards import TERMS, narrow_gap_factor, task_terms, weights_of
from mca_gym.robot import limit_command
from mca_gym.scenarios import Scenario, resolve_scenario
from mca_gym.sensors import ObservationLayout, Sensors
from mca_gym.world import World

_RESET_OPTIONS = ("scenario",)


class MCALimitCycleEnv(gym.Env):
    """Goal reaching among circular obstacles for a unicycle robot, simulated with pymunk.

    ## Description
    A disc robot (radius ``robot_radius``, default 0.2 m) with unicycle kinematics must reach a
    goal in a 10 x 10 m arena among 3-8 circular obstacles that may touch or overlap. The
    scripted expert shipped with the package is the limit-cycle Multi-Controller Architecture
    of Adouane; learned policies are benchmarked against it on the same seeded scenarios.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: ``a[0]`` maps linearly to the forward speed v in
    [0, v_max] (0.5 m/s), ``a[1]`` to the angular speed w in [-w_max, w_max] (2 rad/s). Values
    outside [-1, 1] are clipped; NaN, inf or a wrong shape raise ``ValueError``. The applied
    command then obeys the acceleration limits a_max = 1 m/s^2 and alpha_max = 4 rad/s^2.

    ## Observation Space
    ``Box(-1, 1, (58,), float32)`` with the defaults, everything in the robot frame:

    | index     | name            | meaning                                      | scale            |
    |-----------|-----------------|----------------------------------------------|------------------|
    | 0         | goal_distance   | centre to goal [m]                           | / 15, clip to 1  |
    | 1-2       | goal_cos/sin    | bearing of the goal                          | -                |
    | 3         | v               | forward speed [m/s]                          | / v_max          |
    | 4         | w               | angular speed [rad/s]                        | / w_max          |
    | 5         | robot_radius    | robot radius [m]                             | / 2              |
    | 6-25      | obstacle_0..4   | x, y [m], radius [m], present mask; nearest  | / 7, / 7, / 2, - |
    |           |                 | surface first, slots beyond 5 m are zero     |                  |
    | 26-57     | lidar_0..31     | range [m] at angle 2 pi j / 32 ccw from      | / 5              |
    |           |                 | the heading, obstacles and arena bounds      |                  |

    ``mca_gym.observation_layout(env)`` names these fields and decodes them to SI units.

    ## Rewards
    Sum of the named terms in ``info["reward_terms"]`` (weights in ``RewardConfig``):
    ``progress`` = 1.0 x (previous - current goal distance [m]); ``time`` = -0.01 per step;
    ``collision`` = -10 on touching an obstacle or leaving the arena; ``goal`` = +10 on success;
    ``proximity`` = 0 x max(0, 1 - clearance / 0.2 m) per step; ``narrow_gap`` = 0 x how far the
    robot is into a gap narrower than 2 R_R + 0.8 m between two obstacles (``mca_gym.rewards``;
    weights for reward shaping, 0 in every registered id).
    The reward depends on the state and the action only, never on who drives.

    ## Starting State
    ``reset(seed=...)`` draws a scenario from ``self.np_random`` (``mca_gym.randomization.draw_scenario``):
    start and goal >= 6 m apart, at least one obstacle on the straight line, and a proven
    collision-free path with 0.3 m clearance beyond the robot radius.
    ``reset(options={"scenario": ...})`` runs a given scenario: a dict in the JSON form, a
    ``Scenario``, or a name such as ``"report-two-obstacles"``. The robot starts at rest.

    ## Episode End
    Terminated when the centre is within ``goal_radius`` (0.2 m) of the goal (success), when the
    disc touches an obstacle (swept pymunk query), or when the centre leaves the arena bounds.
    Truncated by the ``TimeLimit`` of the registration (600 steps = 60 s).

    ## Info
    Every step, same keys and types: ``is_success``, ``collision``, ``out_of_bounds`` (bool);
    ``distance_to_goal``, ``path_length``, ``min_clearance`` [m] (float); ``reward_terms``
    (dict of float). Controller facts (mode, switches, V of the acting controller) belong to
    the policy that has them: ``mca_gym.evaluation`` reads them from its ``state``.

    ## Arguments
    ``gym.make("MCA-LimitCycle-v0", config={...}, density="dense", scenario="name")``:
    ``config`` is an ``EnvConfig`` or a nested dict (unknown keys raise); ``density`` selects a
    generator preset; ``scenario`` fixes the scenario of every reset.

    ## Vectorized environment
    ``gym.make_vec(id, num_envs=N)`` returns ``mca_gym.vector.MCAVectorEnv``: the same episodes
    (sub-env i of ``reset(seed=s)`` is this env's ``reset(seed=s + i)``) stepped in numpy.

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}
    _observes_previous_mode = False
    """The supervisor task appends the last step's controller to the observation."""

    def __init__(
        self,
        config: EnvConfig | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        density: str | None = None,
        scenario: Scenario | Mapping[str, Any] | str | None = None,
    ) -> None:
        overrides = {} if density is None else {"density": density}
        self.config = make_env_config(config, **overrides)
        self._weights = weights_of(self.config.reward)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self._fixed_scenario = None if scenario is None else self._representable(resolve_scenario(scenario))
        if self._fixed_scenario is None:
            check_generation(self.config)
        self._sensors = Sensors(self.config.sensor, self.config.robot, self._observes_previous_mode)
        self.layout: ObservationLayout = self._sensors.layout
        self.observation_space = spaces.Box(-1.0, 1.0, (self.layout.size,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._scenario: Scenario | None = None
        self._world: World | None = None
        self._renderer: Any = None
        self._optimal_length: float | None = None

    # -- public, documented accessors ---------------------------------------------------------
    @property
    def scenario(self) -> Scenario:
        """The current episode's scenario (a cognitive planner may read the map from here)."""
        if self._scenario is None:
            raise RuntimeError("call reset() before reading the scenario")
        return self._scenario

    @property
    def optimal_length(self) -> float:
        """Exact shortest length [m] to reach the goal region, clearance = robot radius (cached).

        See ``Scenario.optimal_length``: paths end within ``goal_radius`` of the goal, so the
        reference does too and a perfect policy scores path_ratio = 1.
        """
        if self._optimal_length is None:
            self._optimal_length = self.scenario.optimal_length(self.config.goal_radius)
        return self._optimal_length

    @property
    def pose(self) -> tuple[float, float, float]:
        """Robot pose (x [m], y [m], theta [rad])."""
        if self._world is None:
            raise RuntimeError("call reset() before reading the pose")
        return self._world.pose

    @property
    def trajectory(self) -> list[tuple[float, float]]:
        """Robot centre positions [m] of the episode so far, start included."""
        return self._trajectory

    def episode_metrics(self, truncated: bool = False, controller: ControllerTracker | None = None) -> EpisodeMetrics:
        """DESIGN section 6 metrics of the current episode.

        ``controller``: the acting policy's mode counts (``mca_gym.evaluation`` keeps them).
        """
        return self._tracker.metrics(self.optimal_length, truncated, controller)

    # -- gym API ----------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; every input is checked first, so a rejected reset changes nothing."""
        options = check.keys(options, "reset options", _RESET_OPTIONS)
        seed = check.seed(seed)
        if "scenario" in options:
            scenario = self._representable(resolve_scenario(options["scenario"]))
        else:
            scenario = self._fixed_scenario
        previous = self._np_random, self._np_random_seed
        state = None if previous[0] is None else previous[0].bit_generator.state
        super().reset(seed=seed)
        if scenario is None:
            try:
                scenario = draw_scenario(self.np_random, self.config)
            except BaseException:  # the generator gave up (too tight settings): undo its draws
                self._np_random, self._np_random_seed = previous
                if state is not None:
                    previous[0].bit_generator.state = state
                raise
        self._start_episode(scenario)
        return self._observe(scenario.start), self._info({name: 0.0 for name in self._reward_names})

    def step(self, action: Any):
        if self._world is None:
            raise RuntimeError("call reset() before step()")
        v_cmd, w_cmd = to_command(action, self.config.robot)
        obs, terms, terminated = self._advance(v_cmd, w_cmd)
        return obs, sum(terms.values()), terminated, False, self._info(terms)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human' to make()")
            return None
        if self._renderer is None:
            from mca_gym.render import Renderer

            self._renderer = Renderer(self.config.render, self.render_mode, self.metadata["render_fps"])
        t = self._tracker
        outcome = (
            "success" if t.success else "collision" if t.collision else "left the arena" if t.out_of_bounds else ""
        )
        lidar = self.layout.decode(self._obs)["lidar"]
        return self._renderer.draw(
            self.scenario,
            self._trajectory,
            self.pose,
            self._render_mode_id(),
            lidar,
            self.layout.beam_angles,
            t.steps,
            outcome,
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- internals (shared with the supervisor task) ----------------------------------------------
    _reward_names: tuple[str, ...] = TERMS

    def _render_mode_id(self) -> int:
        """The controller drawn in a frame: none here (the supervisor task shows its action)."""
        return Mode.UNKNOWN

    def _representable(self, scenario: Scenario) -> Scenario:
        return check.representable(scenario, self.config.sensor.radius_scale)

    def _start_episode(self, scenario: Scenario) -> None:
        self._scenario = scenario
        self._optimal_length = None
        self._world = World(scenario)
        self._sensors.set_scene(scenario.obstacle_array, scenario.goal, scenario.bounds, scenario.robot_radius)
        robot = self.config.robot
        self._tracker = EpisodeTracker(self.config.dt, robot.w_max, scenario.robot_radius, robot.v_max, robot.a_max)
        self._v = self._w = 0.0
        self._trajectory = [scenario.start[:2]]

    def _advance(self, v_cmd: float, w_cmd: float) -> tuple[np.ndarray, dict[str, float], bool]:
        """Apply a command [m/s, rad/s], step the world; returns (obs, reward terms, terminated)."""
        cfg, robot = self.config, self.config.robot
        self._v, self._w = limit_command(
            self._v, self._w, v_cmd, w_cmd, cfg.dt, robot.v_max, robot.w_max, robot.a_max, robot.alpha_max
        )
        collided, travelled, pose = self._world.step(self._v, self._w, cfg.dt, cfg.substeps)
        tracker = self._tracker
        tracker.step(travelled, self._w)
        self._trajectory.append(pose[:2])
        previous = self._distance
        obs = self._observe(pose)
        tracker.collision = collided
        tracker.out_of_bounds = not collided and not self._world.inside_bounds(pose[0], pose[1])
        tracker.success = not (collided or tracker.out_of_bounds) and self._distance <= cfg.goal_radius
        failed = collided or tracker.out_of_bounds
        narrow = self._narrow_gap(pose)
        terms = task_terms(self._weights, previous, self._distance, failed, tracker.success, self._clearance, narrow)
        return obs, terms, tracker.success or failed

    def _narrow_gap(self, pose: tuple[float, float, float]) -> float:
        """:func:`mca_gym.rewards.narrow_gap_factor` at ``pose``; 0 when its term's weight is 0 (not computed)."""
        reward = self.config.reward
        if reward.narrow_gap == 0.0:
            return 0.0
        centres, radii, valid, robot_radius = self._sensors.scene  # the geometry the observation reads
        return narrow_gap_factor(
            pose[0], pose[1], centres[0], radii[0], valid[0], robot_radius[0], reward.narrow_gap_width,
            reward.narrow_gap_distance,
        )  # fmt: skip

    def _observe(self, pose: tuple[float, float, float]) -> np.ndarray:
        x, y, theta = pose
        obs, surface, self._distance = self._sensors.observe(x, y, theta, self._v, self._w)
        self._clearance = self._tracker.observe_clearance(surface)
        self._obs = obs  # the frame draws its lidar
        return obs

    def _info(self, terms: dict[str, float]) -> dict[str, Any]:
        t = self._tracker
        return {
            "is_success": t.success,
            "collision": t.collision,
            "out_of_bounds": t.out_of_bounds,
            "distance_to_goal": self._distance,
            "path_length": t.path_length,
            "min_clearance": t.min_clearance,
            "reward_terms": terms,
        }
