"""``dwa``: the Dynamic Window Approach (Fox, Burgard and Thrun, IEEE RAM 1997), batched over envs.

Every control step, for each env:

1. **Dynamic window.** ``n_v x n_w`` commands (v, w) evenly spaced over what the acceleration
   limits reach in one step from the observed (v, w), within [0, v_max] x [-w_max, w_max].
2. **Forward simulation.** Each command is held for ``horizon`` seconds: the robot drives an exact
   unicycle arc, and ``dist`` is the arc length to its first contact with a sensed obstacle
   (the swept-disc kernels of ``mca_gym.batch``, so contact is exact), or ``clearance_cap`` if none.
3. **Admissible** commands can brake before that contact: v <= sqrt(2 dist a_max).
4. **Objective** (each term in [0, 1]): ``heading`` * (1 - |angle to the goal at the end of the
   horizon| / pi) + ``clearance`` * min(dist, cap) / cap + ``velocity`` * v / v_max. The best
   admissible command is sent; with none, the robot stops (v = 0, w = 0).
5. **Stuck rule** (PythonRobotics' ``dynamic_window_approach``): when the best command and the
   observed speed are both below ``stuck_speed``, turn in place at -w_max.

Departures from the paper, as in the best-known open implementations (PythonRobotics, ROS
``dwa_local_planner``): the heading is scored at the end of the horizon rather than after one step
and braking; the terms are normalised to [0, 1] rather than smoothed by sigma; obstacles come from
the observation (slot circles and unexplained lidar returns, ``baselines.local``), not a map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from mca_gym.baselines.local import LocalPlanner, sensed_obstacles

from mca_gym import validation as check
from mca_gym.batch import unicycle_chord, unicycle_contact


@dataclass(frozen=True)
class DWAConfig:
    """Parameters of the DWA (defaults: the tuned ones, ``docs/experiments/2026-12-15-local-planners.md``)."""

    heading: float = 0.5
    """Weight of the goal heading term (Fox et al.: alpha)."""
    clearance: float = 0.5
    """Weight of the obstacle distance term (beta)."""
    velocity: float = 0.5
    """Weight of the forward speed term (gamma)."""
    horizon: float = 2.5
    """Forward simulation time [s] (Fox et al. and PythonRobotics: about 3 s)."""
    clearance_cap: float = 2.0
    """Arc length [m] at which the distance term saturates; also ``dist`` of a free arc."""
    n_v: int = 5
    """Speed samples across the window."""
    n_w: int = 11
    """Turn-rate samples across the window."""
    stuck_speed: float = 0.01
    """Below this speed [m/s], commanded and observed, the robot turns in place."""
    margin: float = 0.02
    """Added to the robot radius in the contact test [m]."""

    def __post_init__(self) -> None:
        weights = dict.fromkeys(("heading", "clearance", "velocity", "margin"), check.NON_NEGATIVE)
        check.fields(
            self,
            {
                **weights,
                "horizon": check.SCALE,
                "clearance_cap": check.SCALE,
                "stuck_speed": check.NON_NEGATIVE,
                "n_v": check.Interval(2, 101),
                "n_w": check.Interval(2, 101),
            },
        )


class DWAPolicy(LocalPlanner):
    """The DWA behind the ``predict`` contract; memoryless, so ``state`` passes through."""

    def __init__(self, env: Any, config: DWAConfig | None = None) -> None:
        super().__init__(env)
        self.config = config or DWAConfig()
        cfg = self.config
        # (S,) offsets of the window from the observed (v, w): what the acceleration limits reach in one step
        self._grid_v = np.repeat(np.linspace(-1.0, 1.0, cfg.n_v), cfg.n_w) * self.robot.a_max * self.dt
        self._grid_w = np.tile(np.linspace(-1.0, 1.0, cfg.n_w), cfg.n_v) * self.robot.alpha_max * self.dt

    def commands(self, decoded: dict[str, np.ndarray], state: Any, starts: np.ndarray):
        # no arc of the window leaves the disc of radius v_max horizon: farther obstacles cannot be touched
        reach = self.robot.v_max * self.config.horizon + decoded["robot_radius"] + self.config.margin
        v, w = dwa_commands(
            decoded["v"], decoded["w"], decoded["goal"], decoded["robot_radius"],
            *sensed_obstacles(decoded, self.layout, within=reach),
            self._grid_v, self._grid_w, self.robot, self.config,
        )  # fmt: skip
        return v, w, state


def dwa_commands(
    v: np.ndarray,
    w: np.ndarray,
    goal: np.ndarray,
    robot_radius: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    valid: np.ndarray,
    grid_v: np.ndarray,
    grid_w: np.ndarray,
    robot: Any,
    cfg: DWAConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """The DWA's (v [m/s], w [rad/s]) for N envs, everything in the robot frame.

    Args:
        v: (N,) observed forward speed [m/s].
        w: (N,) observed angular speed [rad/s].
        goal: (N, 2) goal position [m].
        robot_radius: (N,) [m].
        centres: (N, M, 2) sensed obstacle centres [m].
        radii: (N, M) their radii [m] (0 for lidar points).
        valid: (N, M) which are present.
        grid_v: (S,) offsets [m/s] of the window's v from the observed v, within +-a_max dt.
        grid_w: (S,) offsets [rad/s] of its w from the observed w, within +-alpha_max dt.
        robot: the env's ``RobotConfig``.
        cfg: the DWA's parameters.
    """
    n, s = len(v), len(grid_v)
    t = cfg.horizon
    cand_v = np.minimum(np.maximum(v[:, None] + grid_v, 0.0), robot.v_max)  # (N, S)
    cand_w = np.minimum(np.maximum(w[:, None] + grid_w, -robot.w_max), robot.w_max)
    flat_v, flat_w = cand_v.reshape(-1), cand_w.reshape(-1)
    zeros = np.zeros(n * s)
    if n > 1:  # each env's obstacles against each of its S arcs (one env's are shared by every row as they are)
        centres, radii, valid = (np.repeat(a, s, axis=0) for a in (centres, radii, valid))
    reach = np.repeat(robot_radius + cfg.margin, s)
    end_x, end_y = unicycle_chord(zeros, flat_v, flat_w, t)
    alpha = unicycle_contact(zeros, zeros, zeros, flat_v, flat_w, t, centres, radii, reach, valid).reshape(n, s)
    hits = alpha < np.inf
    dist = np.where(hits, cand_v * t * np.where(hits, alpha, 0.0), cfg.clearance_cap)  # arc length to the contact
    admissible = (cand_v <= np.sqrt(2.0 * dist * robot.a_max)) & (alpha > 0.0)
    gx, gy = goal[:, :1] - end_x.reshape(n, s), goal[:, 1:] - end_y.reshape(n, s)
    bearing = np.arctan2(gy, gx) - cand_w * t  # goal bearing from the heading at the end of the horizon
    error = np.abs(np.arctan2(np.sin(bearing), np.cos(bearing)))
    score = (
        cfg.heading * (1.0 - error / math.pi)
        + cfg.clearance * np.minimum(dist, cfg.clearance_cap) / cfg.clearance_cap
        + cfg.velocity * cand_v / robot.v_max
    )
    score = np.where(admissible, score, -np.inf)
    pick = np.arange(0, n * s, s) + np.argmax(score, axis=1)  # flat index of each env's best command
    none = ~admissible.any(axis=1)
    best_v = np.where(none, 0.0, flat_v[pick])
    best_w = np.where(none, 0.0, flat_w[pick])
    stuck = (best_v < cfg.stuck_speed) & (v < cfg.stuck_speed)
    return best_v, np.where(stuck, -robot.w_max, best_w)
