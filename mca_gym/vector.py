"""``MCAVectorEnv``: N worlds of an mca-gym id stepped at once in numpy (DESIGN section 8).

    import gymnasium as gym, mca_gym
    envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=256)        # this class
    obs, infos = envs.reset(seed=0)       # sub-env i runs gym.make(id).reset(seed=0 + i)'s episode

The same episodes as ``gym.make``: scenarios come from :func:`mca_gym.randomization.draw_scenario`
with one generator per sub-env, the robot obeys the same :func:`mca_gym.robot.limit_command`,
and the kernels of :mod:`mca_gym.batch` compute the exact geometry pymunk computes for the single
env (swept disc against circles, box arena) and the same observation. A test pins obs (1e-5),
rewards, terminations and step counts to ``gym.make`` over many seeded episodes.

Autoreset (``metadata["autoreset_mode"]``): ``NEXT_STEP`` by default, as Gymnasium's own vector
envs: the step after an episode ends resets that sub-env (its action is ignored, reward 0).
``SAME_STEP`` resets in the ending step and puts the terminal obs and info in ``final_obs`` and
``final_info``. ``DISABLED`` leaves it to the caller (``reset(options={"reset_mask": mask})``).

Infos are Gymnasium's dict of (N,) arrays with ``_key`` masks: every step the single env's keys
(``is_success``, ``collision``, ``out_of_bounds``, ``distance_to_goal``, ``path_length``,
``min_clearance``, ``reward_terms``); when an episode ends, ``episode`` (``r`` return, ``l``
length, ``t`` wall seconds, as ``RecordEpisodeStatistics``) and ``episode_metrics`` (the
DESIGN section 6 counts that need no reference path).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mca_gym import validation as check
from mca_gym.actions import to_commands
from mca_gym.batch import drive, settle
from mca_gym.config import MAX_EPISODE_STEPS, EnvConfig, make_env_config
from mca_gym.metrics import BatchTracker, ControllerTracker, EpisodeMetrics, episode_metrics
from mca_gym.randomization import check_generation, draw_scenario
from mca_gym.rewards import TERMS, narrow_gap_factors, weights_of
from mca_gym.scenarios import Scenario, resolve_scenario
from mca_gym.sensors import BatchSensors
from mca_gym.vector_info import end_info, merge, step_info

_RESET_OPTIONS = ("scenarios", "reset_mask")
_MODES = {m.value: m for m in AutoresetMode}


class MCAVectorEnv(VectorEnv):
    """N worlds of ``MCA-LimitCycle-v0`` (or its variants) in arrays; continuous (v, w) actions.

    Args:
        num_envs: number of worlds N.
        config, density, scenario: as for ``gym.make`` (``scenario`` fixes every sub-env's scenario).
        max_episode_steps: time limit per sub-env [steps] (the registration's 600 by default).
        autoreset_mode: ``"NextStep"`` (default), ``"SameStep"`` or ``"Disabled"``, or the enum.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
    _observes_previous_mode = False

    def __init__(
        self,
        num_envs: int,
        config: EnvConfig | Mapping[str, Any] | None = None,
        density: str | None = None,
        scenario: Scenario | Mapping[str, Any] | str | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError("MCAVectorEnv does not render; use gym.make(id, render_mode=...) for frames")
        mode = _MODES.get(autoreset_mode, autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
        if not isinstance(mode, AutoresetMode):
            raise ValueError(f"autoreset_mode must be one of {sorted(_MODES)}, got {autoreset_mode!r}")
        limit = MAX_EPISODE_STEPS if max_episode_steps is None else max_episode_steps
        if isinstance(limit, bool) or not isinstance(limit, int | np.integer) or limit < 1:
            raise ValueError(f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}")
        self.num_envs = n = int(num_envs)
        self.max_episode_steps = int(limit)
        self.config = make_env_config(config, **({} if density is None else {"density": density}))
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.render_mode = None
        self._fixed = None if scenario is None else self._checked(resolve_scenario(scenario))
        if self._fixed is None:
            check_generation(self.config)
        self._sensors = BatchSensors(self.config.sensor, self.config.robot, self._observes_previous_mode)
        self.layout = self._sensors.layout
        self.single_observation_space = spaces.Box(-1.0, 1.0, (self.layout.size,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self._define_action_space()
        self._rngs = [seeding.np_random()[0] for _ in range(n)]
        self._scenarios: list[Scenario | None] = [None] * n
        self._optimal = np.full(n, np.nan)  # per sub-env, computed on demand
        self._pose = np.zeros((n, 3))
        self._v, self._w = np.zeros(n), np.zeros(n)
        self._goal, self._bounds, self._robot_radius = np.zeros((n, 2)), np.zeros((n, 4)), np.ones(n)
        self._centres, self._radii, self._valid = np.zeros((n, 0, 2)), np.zeros((n, 0)), np.zeros((n, 0), bool)
        self._distance = np.zeros(n)
        self._clearance = np.full(n, np.inf)
        """Gap [m] from each robot's disc to its nearest obstacle surface, at the last observation."""
        self._narrow = np.zeros(n)
        """:func:`mca_gym.rewards.narrow_gap_factor` of each robot at the last observation (0 if unweighted)."""
        self._tracker = BatchTracker(n, self.config.robot.w_max)
        robot = self.config.robot
        self._limits = (float(robot.v_max), float(robot.w_max), float(robot.a_max), float(robot.alpha_max))
        self._weights = weights_of(self.config.reward)
        self._returns, self._started_at = np.zeros(n), np.zeros(n)
        self._ended = np.zeros(n, dtype=bool)
        self._obs = np.zeros((n, self.layout.size), dtype=np.float32)
        self._was_reset = False

    _reward_names: tuple[str, ...] = TERMS

    def _define_action_space(self) -> None:
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    # -- documented accessors ----------------------------------------------------------------------
    @property
    def scenarios(self) -> list[Scenario]:
        """The scenario of each sub-env's current episode."""
        if not self._was_reset:
            raise RuntimeError("call reset() before reading the scenarios")
        return list(self._scenarios)  # type: ignore[arg-type]

    @property
    def poses(self) -> np.ndarray:
        """(N, 3) robot poses (x [m], y [m], theta [rad]); theta is continuous (not wrapped)."""
        return self._pose.copy()

    def optimal_length(self, i: int) -> float:
        """Exact shortest length [m] to reach sub-env i's goal region (``Scenario.optimal_length``), cached."""
        if np.isnan(self._optimal[i]):
            self._optimal[i] = self.scenarios[i].optimal_length(self.config.goal_radius)
        return float(self._optimal[i])

    def episode_metrics(
        self, i: int, truncated: bool = False, controller: ControllerTracker | None = None
    ) -> EpisodeMetrics:
        """DESIGN section 6 metrics of sub-env i's current (or just ended) episode.

        ``controller``: the acting policy's mode counts (``mca_gym.evaluation`` keeps them).
        """
        t = self._tracker
        return episode_metrics(
            success=t.success[i],
            collision=t.collision[i],
            out_of_bounds=t.out_of_bounds[i],
            truncated=truncated,
            steps=t.steps[i],
            path_length=t.path_length[i],
            min_clearance=t.min_clearance[i],
            steering_reversals=t.steering_reversals[i],
            dt=self.config.dt,
            optimal_length=self.optimal_length(i),
            switches=0 if controller is None else controller.switches,
            obstacles_avoided=0 if controller is None else len(controller.avoided),
            v_max=self.config.robot.v_max,
            a_max=self.config.robot.a_max,
        )

    # -- VectorEnv API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every sub-env, or those of ``options["reset_mask"]``; returns (obs (N, D), infos)."""
        n = self.num_envs
        options = check.keys(options, "reset options", _RESET_OPTIONS)
        mask = check.mask(options.get("reset_mask"), n, "reset_mask")
        seeds = check.seeds(seed, n)
        given = self._given_scenarios(options.get("scenarios"), mask)
        previous = list(self._rngs)  # everything is checked: now the state changes
        states = {i: self._rngs[i].bit_generator.state for i in np.flatnonzero(mask)}
        try:
            for i in states:
                if seeds[i] is not None:
                    self._rngs[i] = seeding.np_random(seeds[i])[0]
            self._start(mask, given)  # samples every scenario before it changes a world
        except BaseException:  # the generator gave up (too tight settings): undo the draws
            self._rngs = previous
            for i, state in states.items():
                previous[i].bit_generator.state = state
            raise
        self._was_reset = True
        return self._obs.copy(), self._step_info(self._zero_terms(), np.ones(n, dtype=bool))

    def step(self, actions: Any):
        """Step every sub-env (NEXT_STEP: those whose episode ended are reset instead)."""
        if not self._was_reset:
            raise RuntimeError("call reset() before step()")
        mode = self.metadata["autoreset_mode"]
        if mode == AutoresetMode.DISABLED and self._ended.any():
            raise ValueError(
                f"sub-env(s) {np.flatnonzero(self._ended).tolist()} ended and autoreset is disabled; "
                "reset them first with reset(options={'reset_mask': mask})"
            )
        resetting = self._ended.copy() if mode == AutoresetMode.NEXT_STEP else np.zeros(self.num_envs, bool)
        active = ~resetting
        v_cmd, w_cmd = self._commands(actions, active)  # validates: nothing has changed before
        if resetting.any():  # new episodes first, so one pass of the sensors observes them with the others
            self._start(resetting, [None] * self.num_envs, observe=False)
        observed = active | resetting
        obs, terms, reward, terminated = self._advance(active, v_cmd, w_cmd, observe=observed)
        for name, value in self._controller_terms(active).items():  # the single env's sum, in its order
            terms[name] = value
            reward = reward + value
        truncated = active & (self._tracker.steps >= self.max_episode_steps)
        ended = terminated | truncated
        self._returns += reward
        # the worlds reset before this step report their new episode's first info (reward terms 0)
        infos = self._step_info(terms, observed)
        if ended.any():
            infos |= end_info(
                self._tracker, self._returns, self._started_at, ended, truncated & ~terminated, self.config.dt
            )
        if mode == AutoresetMode.SAME_STEP and ended.any():
            final = np.full(self.num_envs, None, dtype=object)  # Gymnasium's layout: one array per row
            for i in np.flatnonzero(ended):
                final[i] = obs[i].copy()
            infos["final_obs"] = final
            infos["_final_obs"] = ended.copy()
            # nested dicts copied: the merge below replaces their rows with the new episodes'
            infos["final_info"] = {k: dict(v) if isinstance(v, dict) else v for k, v in infos.items()}
            infos["_final_info"] = ended.copy()
            self._start(ended, [None] * self.num_envs)
            self._merge_start_info(infos, ended)
            self._ended[:] = False
        else:
            self._ended = ended
        return self._obs.copy(), reward, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release: no processes, no windows."""

    # -- internals --------------------------------------------------------------------------------
    def _given_scenarios(self, value: Any, mask: np.ndarray) -> list[Scenario | None]:
        n = self.num_envs
        if value is None:
            return [None] * n
        if isinstance(value, str | bytes | Mapping) or not isinstance(value, Sequence) or len(value) != n:
            raise ValueError(f"options['scenarios'] must be a list of {n} scenarios (dict, Scenario, name or None)")
        given: list[Scenario | None] = []
        for i, spec in enumerate(value):
            if spec is None or not mask[i]:
                given.append(None)
                continue
            try:
                given.append(self._checked(resolve_scenario(spec)))
            except ValueError as err:
                raise ValueError(f"options['scenarios'][{i}]: {err}") from None
        return given

    def _checked(self, scenario: Scenario) -> Scenario:
        return check.representable(scenario, self.config.sensor.radius_scale)

    def _start(self, mask: np.ndarray, given: list[Scenario | None], observe: bool = True) -> None:
        """New episodes in the sub-envs of ``mask`` (given scenario, else the fixed one, else sampled).

        ``observe=False`` leaves their first observation to the caller's next ``_observe``.
        """
        chosen = {}  # given scenarios and the fixed one were checked on the way in
        for i in np.flatnonzero(mask).tolist():
            chosen[i] = given[i] or self._fixed or self._checked(draw_scenario(self._rngs[i], self.config))
        self._place(chosen)
        self._optimal[mask] = np.nan
        self._v[mask] = self._w[mask] = 0.0
        self._tracker.restart(mask)
        self._returns[mask] = 0.0
        self._started_at[mask] = time.perf_counter()
        self._ended[mask] = False
        self._start_controllers(mask)
        if observe:
            self._observe(mask)

    def _place(self, chosen: dict[int, Scenario]) -> None:
        """Write each new episode's start, goal, bounds, robot radius and obstacles into world rows."""
        for i, s in chosen.items():
            self._scenarios[i] = s
        width = max([len(s.obstacles) for s in chosen.values()], default=0)
        if width > self._valid.shape[1]:  # padding grows to the largest map seen, never shrinks
            pad = width - self._valid.shape[1]
            self._centres = np.pad(self._centres, ((0, 0), (0, pad), (0, 0)))
            self._radii = np.pad(self._radii, ((0, 0), (0, pad)))
            self._valid = np.pad(self._valid, ((0, 0), (0, pad)))
        for i, s in chosen.items():  # row by row: faster than fancy indexing for the few worlds a step resets
            self._pose[i] = s.start
            self._goal[i], self._bounds[i], self._robot_radius[i] = s.goal, s.bounds, s.robot_radius
            self._valid[i], self._centres[i], self._radii[i] = False, 0.0, 0.0
            if s.obstacles:
                m, arr = len(s.obstacles), s.obstacle_array
                self._centres[i, :m], self._radii[i, :m], self._valid[i, :m] = arr[:, :2], arr[:, 2], True

    def _start_controllers(self, mask: np.ndarray) -> None:
        """Forget the controller memory of the sub-envs of ``mask`` (the supervisor task has one)."""

    def _controller_terms(self, active: np.ndarray) -> dict[str, np.ndarray]:
        """Reward terms of the controllers the action ran (the supervisor task's switch term)."""
        return {}

    def _commands(self, actions: Any, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Validated, clipped actions (N, 2) -> (v [m/s], w [rad/s]); as ``mca_gym.actions.to_command``."""
        return to_commands(actions, self.config.robot, self.num_envs)

    def _advance(
        self, active: np.ndarray, v_cmd: np.ndarray, w_cmd: np.ndarray, observe: np.ndarray
    ) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """Drive the worlds of ``active`` (:func:`mca_gym.batch.drive`), observe those of ``observe``, settle.

        Returns (obs, the task's reward terms and their sum, terminated); all 0 or False outside
        ``active`` (a world that resets earns nothing).
        """
        cfg, t = self.config, self._tracker
        geometry = self._centres, self._radii, self._robot_radius, self._valid
        collided, travelled, inside = drive(
            self._pose, self._v, self._w, v_cmd, w_cmd, self._limits, cfg.dt, cfg.substeps, *geometry, self._bounds,
            active,
        )  # fmt: skip
        previous = self._distance.copy()
        self._observe(observe)
        terms = np.empty((len(TERMS), self.num_envs))
        terminated, reward = settle(
            active, collided, inside, travelled, self._w, previous, self._distance, self._clearance, self._narrow,
            cfg.goal_radius, self._weights, t.w_threshold, (t.steps, t.path_length, t.steering_reversals, t.last_sign),
            (t.success, t.collision, t.out_of_bounds), terms,
        )  # fmt: skip
        return self._obs, dict(zip(TERMS, terms, strict=True)), reward, terminated

    def _observe(self, mask: np.ndarray) -> None:
        """Observe the worlds of ``mask``; the others keep their rows."""
        surface = np.full(self.num_envs, np.inf)
        self._sensors.observe(
            self._obs, surface, self._distance, mask, self._pose, self._v, self._w, self._goal, self._bounds,
            self._robot_radius, self._centres, self._radii, self._valid,
        )  # fmt: skip
        clearance = self._tracker.observe_clearance(mask, surface, self._robot_radius)
        self._clearance = np.where(mask, clearance, self._clearance)
        reward = self.config.reward
        if reward.narrow_gap != 0.0:
            narrow_gap_factors(
                self._narrow, mask, self._pose, self._centres, self._radii, self._valid, self._robot_radius,
                reward.narrow_gap_width, reward.narrow_gap_distance,
            )  # fmt: skip

    def _zero_terms(self) -> dict[str, np.ndarray]:
        return {name: np.zeros(self.num_envs) for name in self._reward_names}

    def _step_info(self, terms: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, Any]:
        return step_info(self._tracker, self._distance, terms, mask) | self._controller_info(mask)

    def _merge_start_info(self, infos: dict[str, Any], mask: np.ndarray) -> None:
        """Overwrite the rows of ``mask`` with the first info of their new episodes (reward terms 0)."""
        for key, value in self._step_info(self._zero_terms(), mask).items():
            merge(infos, key, value, mask)

    def _controller_info(self, mask: np.ndarray) -> dict[str, Any]:
        """Info of the controllers the action ran (the supervisor task's ``mode``, ``switches``, ...)."""
        return {}
