"""The MCA run on observations: odometry, obstacle memory and the supervisor, for one world.

One component, used by the expert policy (``mca_gym.policies``) and by the supervisor task
(``mca_gym.envs.supervisor_env``), so neither reaches into the other. It acts on the
**observation alone** (DESIGN section 4): it decodes the goal and the nearest obstacles,
integrates its own odometry from the observed (v, w) (the env integrates the exact unicycle arc,
so this dead reckoning is exact), keeps a map of the obstacles it has seen, and runs
:func:`mca_gym.controllers.supervisor.supervise`. All per-episode memory is in
:class:`MCAMemory`; the controller facts of a step are its ``supervisor.mode``, ``.lyapunov``
and ``.active``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from mca_gym.controllers.attraction import PIDState, pid_attraction_command
from mca_gym.controllers.supervisor import (
    SupervisorConfig,
    SupervisorMemory,
    cell_keys,
    remember_blocked_points,
    remember_obstacles,
    supervise,
)
from mca_gym.robot import Pose, offset_point, unicycle_step

ATTRACTIONS = ("lyapunov", "pid")
"""Attraction controllers: u = -K M^-1 e, or the report's PID variant."""


class Returns(NamedTuple):
    """One world's lidar returns that no remembered obstacle explains (:meth:`MCA.unexplained_returns`)."""

    points: np.ndarray
    """(K, 2) hit points [m], episode frame."""
    cells: list[int]
    """Their grid cells (``supervisor.cell_keys``), the supervisor's memory keys."""


@dataclass
class MCAMemory:
    """Per-episode memory of the MCA in one world."""

    pose: Pose = (0.0, 0.0, 0.0)
    """Odometry pose in the episode frame (origin and heading of the start pose)."""
    supervisor: SupervisorMemory = field(default_factory=SupervisorMemory)
    pid: PIDState = field(default_factory=PIDState)
    started: bool = False
    """Whether a step was taken (the next one integrates odometry first)."""


class MCA:
    """Adouane's limit-cycle MCA on decoded observations (``ObservationLayout.decode``) of one world.

    ``mca_gym.policies.mca_for(env_config, layout)`` builds one from an env's config and layout.

    Args:
        dt: control step [s] (odometry, PID, stuck timer).
        v_max: forward speed limit [m/s].
        w_max: angular speed limit [rad/s].
        lidar_range: range [m] at which a beam reads "no return".
        beam_angles: (n,) beam angles in the robot frame [rad].
        config: supervisor and controller parameters.
        attraction: one of :data:`ATTRACTIONS`.
    """

    def __init__(
        self,
        dt: float,
        v_max: float,
        w_max: float,
        lidar_range: float,
        beam_angles: np.ndarray,
        config: SupervisorConfig | None = None,
        attraction: str = "lyapunov",
    ) -> None:
        if attraction not in ATTRACTIONS:
            raise ValueError(f"attraction must be one of {ATTRACTIONS}, got {attraction!r}")
        self.dt, self.v_max, self.w_max = dt, v_max, w_max
        self.lidar_range = lidar_range
        self.beam_angles = np.asarray(beam_angles, dtype=float)
        self.config = config or SupervisorConfig()
        self.attraction = attraction

    def act(self, memory: MCAMemory, obs: dict[str, Any]) -> tuple[float, float]:
        """One control step from one decoded observation (``layout.decode``); returns (v [m/s], w [rad/s])."""
        self.perceive(memory, obs)
        return self.decide(memory, obs, self.unexplained_returns(obs["lidar"][None], [memory])[0])

    def perceive(self, memory: MCAMemory, obs: dict[str, Any]) -> None:
        """The first part of :meth:`act`: odometry over the last step, then the seen obstacles into memory."""
        if memory.started:  # dead reckoning over the last step with the speeds it applied
            memory.pose = unicycle_step(memory.pose, float(obs["v"]), float(obs["w"]), self.dt)
        memory.started = True
        seen = [
            (*offset_point(memory.pose, ox, oy), r)
            for (ox, oy, r), m in zip(obs["obstacles"].tolist(), obs["obstacle_mask"].tolist(), strict=True)
            if m
        ]
        remember_obstacles(memory.supervisor, seen, self.config.match_tolerance)

    def decide(self, memory: MCAMemory, obs: dict[str, Any], returns: Returns) -> tuple[float, float]:
        """The last part of :meth:`act`: the unexplained ``returns`` into memory, then the supervisor's command."""
        dt, v_max, w_max = self.dt, self.v_max, self.w_max
        goal = offset_point(memory.pose, *obs["goal"])  # robot frame -> episode frame
        sup = memory.supervisor
        remember_blocked_points(sup, returns.points, returns.cells)
        attract = None
        if self.attraction == "pid":

            def attract(pose: Pose, target: tuple[float, float]) -> tuple[float, float, float]:
                v, w, lyapunov, memory.pid = pid_attraction_command(
                    pose, target, memory.pid, dt, v_max, w_max, self.config.attraction
                )
                return v, w, lyapunov

        return supervise(memory.pose, goal, float(obs["robot_radius"]), sup, dt, v_max, w_max, self.config, attract)

    def unexplained_returns(self, ranges: np.ndarray, memories: list[MCAMemory]) -> list[Returns]:
        """Per world, the lidar hit points (K, 2) [m] (episode frame) that lie on no remembered obstacle circle.

        Walls and obstacles not (yet) in the slots. ``ranges``: (N, n) [m], one row per memory (at
        its pose after :meth:`perceive`). Computed for all worlds at once; rows never mix.
        """
        hit = ranges < self.lidar_range * 0.999
        out = [Returns(np.empty((0, 2)), []) for _ in memories]
        rows = np.flatnonzero(hit.any(axis=1))
        if not len(rows):
            return out
        poses = np.array([memories[i].pose for i in rows])
        angles = poses[:, 2:3] + self.beam_angles
        near = ranges[rows]
        px, py = poses[:, 0:1] + near * np.cos(angles), poses[:, 1:2] + near * np.sin(angles)
        keep = hit[rows]
        known = [memories[i].supervisor.obstacle_array for i in rows]
        width = max(len(a) for a in known)
        if width:  # remembered circles, padded (padding is never close)
            circles = np.zeros((len(rows), width, 3))
            valid = np.zeros((len(rows), width), dtype=bool)
            for k, array in enumerate(known):
                circles[k, : len(array)], valid[k, : len(array)] = array, True
            centre_x, centre_y = circles[:, None, :, 0], circles[:, None, :, 1]
            gap = np.abs(np.hypot(px[..., None] - centre_x, py[..., None] - centre_y) - circles[:, None, :, 2])
            keep &= np.where(valid[:, None, :], gap, np.inf).min(axis=2) > 0.02
        points = np.stack([px, py], axis=-1)
        keys = cell_keys(points)  # the supervisor's dedup cells, for all worlds at once
        for k, i in enumerate(rows.tolist()):
            out[i] = Returns(points[k][keep[k]], keys[k][keep[k]].tolist())
        return out
