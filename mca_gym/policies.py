"""The scripted MCA expert as an SB3-style policy: ``predict(obs, state, episode_start)``.

The expert acts on the **observation alone** (DESIGN section 4): it decodes the goal and the
nearest obstacles from the observation, integrates its own odometry from the observed (v, w)
(the env integrates the exact unicycle arc, so this dead reckoning is exact), keeps a map of the
obstacles it has seen, and runs the supervisor of ``mca_gym.controllers.supervisor``. All of
that per-episode memory lives in the returned ``state`` and is reset by ``episode_start``, so one
policy object drives a vector env and ``evaluate_policy`` scores it like PPO.

Policies with controller modes expose them: ``ExpertState.modes``, ``.lyapunov`` and
``.avoided`` per env; the evaluation loop forwards them to the env with
``env.unwrapped.report_controller`` so ``info["mode"]`` and the switch counts are exact.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mca_gym.actions import from_command
from mca_gym.config import EnvConfig, make_env_config
from mca_gym.controllers.attraction import PIDState, pid_attraction_command
from mca_gym.controllers.supervisor import (
    SupervisorConfig,
    SupervisorMemory,
    remember_blocked_points,
    remember_obstacles,
    supervise,
)
from mca_gym.robot import offset_point, unicycle_step
from mca_gym.sensors import ObservationLayout


@dataclass
class _EpisodeMemory:
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Odometry pose in the episode frame (origin and heading of the start pose)."""
    supervisor: SupervisorMemory = field(default_factory=SupervisorMemory)
    pid: PIDState = field(default_factory=PIDState)
    started: bool = False


class ControllerState:
    """Per-env state of a policy with controller modes; subclasses say how to read one env's."""

    def _controller(self, i: int) -> tuple[int, float, int | None]:
        """(mode, V of the active controller, avoided obstacle id or None) of env i."""
        raise NotImplementedError

    def __len__(self) -> int:
        raise NotImplementedError

    @property
    def modes(self) -> np.ndarray:
        """Active controller per env: 0 attraction, 1 avoid-cw, 2 avoid-ccw."""
        return np.array([self._controller(i)[0] for i in range(len(self))])

    @property
    def lyapunov(self) -> np.ndarray:
        """V of the active controller per env (V1 [m^2] or V2 [rad^2])."""
        return np.array([self._controller(i)[1] for i in range(len(self))])

    @property
    def avoided(self) -> list[int | None]:
        """The policy's own id of the avoided obstacle per env, None in attraction."""
        return [self._controller(i)[2] for i in range(len(self))]


@dataclass
class ExpertState(ControllerState):
    """Per-env memory of the expert, returned and taken back by ``predict``."""

    episodes: list[_EpisodeMemory]

    def __len__(self) -> int:
        return len(self.episodes)

    def _controller(self, i: int) -> tuple[int, float, int | None]:
        sup = self.episodes[i].supervisor
        return sup.mode, sup.lyapunov, sup.active


class ExpertPolicy:
    """Adouane's limit-cycle MCA (Lyapunov attraction + limit-cycle avoidance + supervisor).

    Args:
        env_config: the env's config (``env.unwrapped.config``), for the observation scaling,
            the speed limits and dt. Defaults to ``EnvConfig()``.
        config: supervisor and controller parameters.
        attraction: ``"lyapunov"`` (u = -K M^-1 e) or ``"pid"`` (the report's PID variant).
        layout: the env's observation layout (``env.unwrapped.layout``); default: the one of
            ``env_config`` without the supervisor task's previous-mode entries.
    """

    def __init__(
        self,
        env_config: EnvConfig | dict[str, Any] | None = None,
        config: SupervisorConfig | None = None,
        attraction: str = "lyapunov",
        layout: ObservationLayout | None = None,
    ) -> None:
        if attraction not in ("lyapunov", "pid"):
            raise ValueError(f"attraction must be 'lyapunov' or 'pid', got {attraction!r}")
        self.env_config = env_config if isinstance(env_config, EnvConfig) else make_env_config(env_config)
        self.config = config or SupervisorConfig()
        self.attraction = attraction
        self.layout = layout or ObservationLayout(self.env_config.sensor, self.env_config.robot)

    @classmethod
    def for_env(cls, env: Any, **kwargs: Any) -> ExpertPolicy:
        """An expert matched to ``env``'s config and observation layout (never reads the map)."""
        return cls(env.unwrapped.config, layout=env.unwrapped.layout, **kwargs)

    def predict(
        self,
        observation: np.ndarray,
        state: ExpertState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, ExpertState]:
        """Actions for one observation (D,) or a batch (B, D); SB3's ``predict`` contract."""
        obs = np.asarray(observation, dtype=np.float64)
        batched = obs.ndim == 2
        obs = np.atleast_2d(obs)
        if obs.shape[1] != self.layout.size or not np.all(np.isfinite(obs)):
            raise ValueError(
                f"observation must be finite with {self.layout.size} entries per env, got shape {obs.shape}"
            )
        n = obs.shape[0]
        if state is None or len(state.episodes) != n:
            state = ExpertState([_EpisodeMemory() for _ in range(n)])
        starts = np.ones(n, dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool).reshape(n)
        decoded = self.layout.decode(obs)
        commands = np.empty((n, 2))
        for i in range(n):
            if starts[i] and state.episodes[i].started:
                state.episodes[i] = _EpisodeMemory()
            commands[i] = self._act(state.episodes[i], {k: v[i] for k, v in decoded.items()})
        actions = from_command(commands[:, 0], commands[:, 1], self.env_config.robot)
        return (actions if batched else actions[0]), state

    def _act(self, memory: _EpisodeMemory, obs: dict[str, np.ndarray]) -> tuple[float, float]:
        cfg, robot = self.env_config, self.env_config.robot
        if memory.started:  # dead reckoning over the last step with the speeds it applied
            memory.pose = unicycle_step(memory.pose, float(obs["v"]), float(obs["w"]), cfg.dt)
        memory.started = True
        goal = offset_point(memory.pose, *obs["goal"])  # robot frame -> episode frame
        seen = [
            (*offset_point(memory.pose, ox, oy), r)
            for (ox, oy, r), m in zip(obs["obstacles"], obs["obstacle_mask"], strict=True)
            if m
        ]
        sup = memory.supervisor
        remember_obstacles(sup, seen, self.config.match_tolerance)
        remember_blocked_points(sup, self._unexplained_returns(obs["lidar"], memory.pose, sup.obstacles))
        attract = None
        if self.attraction == "pid":

            def attract(pose: tuple[float, float, float], target: tuple[float, float]) -> tuple[float, float, float]:
                v, w, lyapunov, memory.pid = pid_attraction_command(
                    pose, target, memory.pid, cfg.dt, robot.v_max, robot.w_max, self.config.attraction
                )
                return v, w, lyapunov

        return supervise(
            memory.pose, goal, float(obs["robot_radius"]), sup, cfg.dt, robot.v_max, robot.w_max, self.config, attract
        )

    def _unexplained_returns(
        self, ranges: np.ndarray, pose: tuple[float, float, float], obstacles: list[tuple[float, float, float]]
    ) -> np.ndarray:
        """Lidar hit points (episode frame) that lie on no known obstacle circle: walls, unseen obstacles."""
        hit = ranges < self.env_config.sensor.lidar_range * 0.999
        if not hit.any():
            return np.empty((0, 2))
        x, y, theta = pose
        angles = theta + self.layout.beam_angles[hit]
        points = np.stack([x + ranges[hit] * np.cos(angles), y + ranges[hit] * np.sin(angles)], axis=1)
        if obstacles:
            circles = np.array(obstacles)
            gap = np.abs(
                np.hypot(*(points[:, None, :] - circles[None, :, :2]).transpose(2, 0, 1)) - circles[None, :, 2]
            )
            points = points[gap.min(axis=1) > 0.02]
        return points
