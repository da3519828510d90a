"""The MCA run on observations: odometry, obstacle memory and the supervisor, for any number of worlds.

One component, used by the expert policy (``mca_gym.policies``) and by the supervisor task
(``mca_gym.envs.supervisor_env``, ``mca_gym.vector_supervisor``), so neither reaches into the
other. It acts on the **observation alone** (DESIGN section 4): it decodes the goal and the
nearest obstacles, integrates its own odometry from the observed (v, w) (the env integrates the
exact unicycle arc, so this dead reckoning is exact), keeps a map of the obstacles it has seen,
and runs the supervisor's rules (``mca_gym.controllers.supervisor``). All per-episode memory is
in :class:`mca_gym.controllers.memory.MCAMemory`, one row per world; the controller facts of a
step are its ``mode``, ``lyapunov`` and ``active`` rows.

Each world's step is compiled and runs on its own row; only the shortest-path query of rule 4
(a few times per episode) runs in Python.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mca_gym.controllers.direction import shortest_side
from mca_gym.controllers.memory import MCAMemory, MemoryArrays, remember_obstacle, remember_return
from mca_gym.controllers.supervisor import (
    PENDING,
    Rules,
    SupervisorConfig,
    avoid,
    choose,
    extent,
    rules_for,
    settle,
)
from mca_gym.robot import body_point, unicycle_displacement

ATTRACTIONS = ("lyapunov", "pid")
"""Attraction controllers: u = -K M^-1 e, or the report's PID variant."""


class MCA:
    """Adouane's limit-cycle MCA on decoded observations (``ObservationLayout.decode``).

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
        self.lidar_range = float(lidar_range)
        self.beam_angles = np.ascontiguousarray(beam_angles, dtype=float)
        self.config = config or SupervisorConfig()
        self.attraction = attraction
        self.rules = rules_for(self.config, dt, v_max, w_max, attraction == "pid")

    def act(self, memory: MCAMemory, rows: np.ndarray, obs: dict[str, np.ndarray]) -> np.ndarray:
        """One control step in the worlds ``rows`` (indices) from decoded observations of all worlds.

        ``obs``: ``layout.decode`` of (N, D) observations, row i for world i of ``memory``.
        Returns (len(rows), 2) commands v [m/s], w [rad/s].
        """
        rows = np.asarray(rows, dtype=np.int64)
        n_slots, n_beams = obs["obstacle_mask"].shape[1], obs["lidar"].shape[1]
        memory.reserve(n_slots, n_beams)
        m = memory.arrays
        if not self.config.hold_direction:
            m.direction[rows] = 0  # rule 4 decides every cluster's side afresh
        commands, goals, chosen = np.zeros((len(rows), 2)), np.zeros((len(rows), 2)), np.zeros(len(rows), np.int64)
        _step(
            rows, m, obs["obstacles"], obs["obstacle_mask"], obs["goal"], obs["v"], obs["w"], obs["lidar"],
            obs["robot_radius"], self.beam_angles, self.lidar_range, self.rules, commands, goals, chosen,
        )  # fmt: skip
        for k in np.flatnonzero(chosen == PENDING).tolist():  # rule 4 by the shortest-path query
            i, (gx, gy) = int(rows[k]), goals[k].tolist()
            settle(m, i, self._shortest_side(m, i, (gx, gy)))
            commands[k] = avoid(m, i, gx, gy, self.rules)
        return commands

    def _shortest_side(self, m: MemoryArrays, i: int, goal: tuple[float, float]) -> int:
        """Rule 4's direction for the active obstacle's cluster (the visible extent if the sensed map has no way)."""
        n, chosen = int(m.count[i]), int(m.active[i])
        x, y = m.pose[i, 0], m.pose[i, 1]
        obstacles, radii = m.obstacles[i, :n].tolist(), m.radii[i, :n].tolist()
        blocked = m.points[i, : m.n_points[i]]
        s = shortest_side((x, y), goal, chosen, obstacles, radii, blocked, self.config.limit_cycle.safety_margin)
        return extent(m, i, goal[0], goal[1]) if s is None else s


@njit(cache=True, error_model="numpy")
def _step(
    rows: np.ndarray,
    m: MemoryArrays,
    obstacles: np.ndarray,
    obstacle_mask: np.ndarray,
    goal: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    lidar: np.ndarray,
    robot_radius: np.ndarray,
    beam_angles: np.ndarray,
    lidar_range: float,
    rules: Rules,
    commands: np.ndarray,
    goals: np.ndarray,
    chosen: np.ndarray,
) -> None:
    """Per world of ``rows``: odometry, obstacle and range-return memory, the supervisor's rules.

    Fills ``commands`` (v, w), ``goals`` (the goal in the odometry frame [m]) and ``chosen`` (the
    avoided obstacle, -1 in attraction, ``PENDING`` when the command awaits rule 4's query).
    """
    enters, dist = np.zeros(m.obstacles.shape[1], dtype=np.bool_), np.zeros(m.obstacles.shape[1])
    for k in range(len(rows)):
        i = rows[k]
        if m.started[i]:  # dead reckoning over the last step with the speeds it applied (robot.unicycle_step)
            dx, dy = unicycle_displacement(m.pose[i, 2], v[i], w[i], rules.dt)
            m.pose[i, 0], m.pose[i, 1] = m.pose[i, 0] + dx, m.pose[i, 1] + dy
            m.pose[i, 2] = m.pose[i, 2] + w[i] * rules.dt
        m.started[i] = True
        x, y, theta = m.pose[i, 0], m.pose[i, 1], m.pose[i, 2]
        c, s = np.cos(theta), np.sin(theta)
        for q in range(obstacle_mask.shape[1]):  # rule 1; robot frame -> odometry frame
            if obstacle_mask[i, q]:
                ox, oy, r = obstacles[i, q, 0], obstacles[i, q, 1], obstacles[i, q, 2]
                px, py = body_point(x, y, c, s, ox, oy)
                remember_obstacle(m, i, px, py, r, rules.match_tolerance)
        count = m.count[i]
        for b in range(lidar.shape[1]):  # rule 7: returns that lie on no remembered circle
            reach = lidar[i, b]
            if not reach < lidar_range * 0.999:
                continue
            angle = theta + beam_angles[b]
            px, py = x + reach * np.cos(angle), y + reach * np.sin(angle)
            explained = False
            for q in range(count):
                dx, dy, r = px - m.obstacles[i, q, 0], py - m.obstacles[i, q, 1], m.obstacles[i, q, 2]
                if abs(dx) > r + 0.03 or abs(dy) > r + 0.03:  # then |hypot - r| > 0.02: skip the hypot
                    continue
                if abs(np.hypot(dx, dy) - r) <= 0.02:
                    explained = True
                    break
            if not explained:
                remember_return(m, i, px, py)
        gx, gy = body_point(x, y, c, s, goal[i, 0], goal[i, 1])  # robot frame -> odometry frame
        goals[k, 0], goals[k, 1] = gx, gy
        chosen[k], commands[k, 0], commands[k, 1] = choose(m, i, gx, gy, robot_radius[i], rules, enters, dist)
        if chosen[k] >= 0:
            commands[k, 0], commands[k, 1] = avoid(m, i, gx, gy, rules)
