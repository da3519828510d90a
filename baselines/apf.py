"""``apf``: artificial potential fields (Khatib, IJRR 1986) with virtual-obstacle escape, batched over envs.

The robot descends U = U_att + U_rep, in the robot frame, on what it senses (``baselines.local``):

* **Attraction** (conic beyond ``d_star``, quadratic inside, as in Choset et al., *Principles of
  Robot Motion*, 4.1): F_att = ``k_att`` g min(1, d_star / |g|), g the goal's position.
* **Repulsion** (Khatib's FIRAS function) of each sensed obstacle whose surface gap rho to the
  robot disc is below ``rho0``: |F_rep| = ``k_rep`` (1/rho - 1/rho0) / rho^2, pointing away
  from the obstacle's centre. rho is floored at ``rho_min`` so the force stays finite.
* **Unicycle mapping.** The force's angle psi in the robot frame is the heading error:
  w = ``k_w`` psi (saturated at w_max), v = v_max max(cos psi, 0), and, with ``brake``, v is
  at most sqrt(2 a_max (d - ``margin``)), d the smaller free arc length of the disc driven for 1 s
  at v_max with the commanded and with the observed w (the swept-disc kernels, sensed obstacles).
  Khatib's field acts on the robot's dynamics, so it decelerates as the repulsion grows; a
  kinematic mapping needs this limit to brake in time.
* **Local-minimum escape** (the virtual obstacle of Park and Lee, 2003): odometry integrates the
  observed (v, w) in the episode frame; when the goal distance has not shrunk by
  ``stuck_progress`` within ``stuck_time``, a virtual point obstacle is left at the robot's
  position (repelling with ``k_virtual`` within ``rho_virtual``), up to ``max_virtual`` per
  episode. The escape is deterministic: same observations, same actions.

Known failure modes, which the benchmark measures: local minima in front of concave clusters
(progress stalls until the virtual obstacles fill the well), and oscillation between close
obstacles (steering reversals).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from mca_gym.baselines.local import LocalPlanner, sensed_obstacles

from mca_gym import validation as check
from mca_gym.batch import unicycle_chord, unicycle_contact


@dataclass(frozen=True)
class APFConfig:
    """Parameters of the potential field (defaults: tuned, ``docs/experiments/2026-12-15-local-planners.md``)."""

    k_att: float = 1.0
    """Attraction gain [1/s] (force per metre of goal distance inside d_star)."""
    d_star: float = 1.0
    """Goal distance [m] beyond which the attraction is conic (constant magnitude k_att d_star)."""
    k_rep: float = 0.2
    """Repulsion gain (Khatib's eta) [m^3/s]."""
    rho0: float = 0.5
    """Influence distance of an obstacle's surface [m]."""
    rho_min: float = 0.02
    """Floor of the surface gap in the repulsion [m]."""
    k_w: float = 1.0
    """Heading gain [1/s]: w = k_w psi."""
    k_virtual: float = 0.05
    """Repulsion gain of a virtual obstacle [m^3/s]."""
    rho_virtual: float = 1.0
    """Influence distance of a virtual obstacle [m]."""
    stuck_time: float = 3.0
    """Time without progress [s] after which a virtual obstacle is placed."""
    stuck_progress: float = 0.1
    """Goal-distance decrease [m] that counts as progress."""
    max_virtual: int = 32
    """Virtual obstacles per episode, at most."""
    brake: bool = True
    """Limit v so the robot can stop before the nearest sensed obstacle straight ahead."""
    margin: float = 0.02
    """Distance [m] kept from that obstacle when braking."""

    def __post_init__(self) -> None:
        gains = ("k_att", "k_rep", "k_virtual", "k_w")
        scales = ("d_star", "rho0", "rho_min", "rho_virtual", "stuck_time")
        check.fields(
            self,
            {
                **dict.fromkeys(gains, check.NON_NEGATIVE),
                **dict.fromkeys(scales, check.SCALE),
                "stuck_progress": check.NON_NEGATIVE,
                "margin": check.NON_NEGATIVE,
                "max_virtual": check.Interval(0, 10_000),
            },
        )


@dataclass
class APFState:
    """Per-env memory: odometry, progress timer and virtual obstacles (episode frame)."""

    pose: np.ndarray
    """(N, 3) odometry pose [m, m, rad] in the frame of the episode's start."""
    best: np.ndarray
    """(N,) smallest goal distance [m] since the last progress."""
    since: np.ndarray
    """(N,) time [s] since the last progress."""
    virtual: np.ndarray
    """(N, K, 2) virtual obstacle positions [m]."""
    count: np.ndarray
    """(N,) virtual obstacles placed."""
    started: np.ndarray
    """(N,) whether the env took a step this episode (the next call integrates odometry)."""
    ended: np.ndarray
    """(N,) next-step autoreset: env i returned its terminal observation; it starts anew at the next call."""

    @classmethod
    def empty(cls, n: int, k: int) -> APFState:
        z = np.zeros
        return cls(z((n, 3)), np.full(n, np.inf), z(n), z((n, max(k, 1), 2)), z(n, int), z(n, bool), z(n, bool))

    def restart(self, mask: np.ndarray) -> None:
        self.pose[mask], self.best[mask], self.since[mask] = 0.0, np.inf, 0.0
        self.count[mask], self.started[mask], self.ended[mask] = 0, False, False


class APFPolicy(LocalPlanner):
    """The potential field behind the ``predict`` contract; its memory is an :class:`APFState`."""

    def __init__(self, env: Any, config: APFConfig | None = None) -> None:
        super().__init__(env)
        self.config = config or APFConfig()

    def commands(self, decoded: dict[str, np.ndarray], state: APFState | None, starts: np.ndarray):
        cfg, n = self.config, len(starts)
        if state is None or len(state.best) != n:
            state = APFState.empty(n, cfg.max_virtual)
        fresh = state.ended | (starts & state.started & (not self.next_step_autoreset))
        state.restart(fresh)
        terminal = starts & state.started  # next-step autoreset: a terminal observation; anew at the next call
        state.ended = terminal
        odometry(state, decoded["v"], decoded["w"], self.dt)
        goal = decoded["goal"]
        distance = np.hypot(goal[:, 0], goal[:, 1])
        stuck_check(state, distance, self.dt, cfg)
        centres, radii, valid = sensed_obstacles(decoded, self.layout)
        fx, fy = apf_force(goal, centres, radii, valid, decoded["robot_radius"], cfg)
        vx, vy, v_valid = virtual_in_robot_frame(state)
        rx, ry = repulsion(
            vx, vy, np.zeros(vx.shape), v_valid, decoded["robot_radius"], cfg.k_virtual, cfg.rho_virtual, cfg
        )
        psi = np.arctan2(fy + ry, fx + rx)
        v = self.robot.v_max * np.maximum(np.cos(psi), 0.0)
        w = np.clip(cfg.k_w * psi, -self.robot.w_max, self.robot.w_max)
        if cfg.brake:
            ahead = np.minimum(  # the commanded turn, and the one the robot still has (alpha_max limits the change)
                free_arc(w, centres, radii, valid, decoded["robot_radius"], self.robot.v_max),
                free_arc(decoded["w"], centres, radii, valid, decoded["robot_radius"], self.robot.v_max),
            )
            v = np.minimum(v, np.sqrt(2.0 * self.robot.a_max * np.maximum(ahead - cfg.margin, 0.0)))
        state.started |= ~terminal
        return np.where(terminal, 0.0, v), np.where(terminal, 0.0, w), state


def odometry(state: APFState, v: np.ndarray, w: np.ndarray, dt: float) -> None:
    """Integrate the observed (v [m/s], w [rad/s]) of the last step into the pose of the started envs."""
    moved = state.started
    dx, dy = unicycle_chord(state.pose[:, 2], v, w, dt)
    state.pose[:, 0] += np.where(moved, dx, 0.0)
    state.pose[:, 1] += np.where(moved, dy, 0.0)
    state.pose[:, 2] += np.where(moved, w * dt, 0.0)


def stuck_check(state: APFState, distance: np.ndarray, dt: float, cfg: APFConfig) -> None:
    """Advance the progress timers; leave a virtual obstacle where an env has stalled for ``stuck_time``."""
    progressed = distance < state.best - cfg.stuck_progress
    state.best = np.where(progressed | ~np.isfinite(state.best), distance, state.best)
    state.since = np.where(progressed, 0.0, state.since + dt * state.started)
    stalled = (state.since >= cfg.stuck_time) & (state.count < cfg.max_virtual)
    rows = np.flatnonzero(stalled)
    state.virtual[rows, state.count[rows]] = state.pose[rows, :2]
    state.count[rows] += 1
    state.since[rows], state.best[rows] = 0.0, distance[rows]


def virtual_in_robot_frame(state: APFState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x (N, K), y (N, K), valid (N, K)) of the virtual obstacles relative to the robot [m]."""
    c, s = np.cos(state.pose[:, 2])[:, None], np.sin(state.pose[:, 2])[:, None]
    dx = state.virtual[..., 0] - state.pose[:, 0:1]
    dy = state.virtual[..., 1] - state.pose[:, 1:2]
    valid = np.arange(state.virtual.shape[1]) < state.count[:, None]
    return c * dx + s * dy, c * dy - s * dx, valid


def repulsion(
    x: np.ndarray, y: np.ndarray, r: np.ndarray, valid: np.ndarray, robot_radius: np.ndarray, gain: float, rho0: float,
    cfg: APFConfig,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Khatib's repulsion summed over obstacles (centres x, y (N, M) [m], radii r (N, M) [m]): (fx, fy) (N,)."""
    d = np.hypot(x, y)
    rho = np.maximum(d - r - robot_radius[:, None], cfg.rho_min)
    magnitude = np.where(valid & (rho < rho0), gain * (1.0 / rho - 1.0 / rho0) / (rho * rho), 0.0)
    safe = np.where(d > 0.0, d, 1.0)
    return -(magnitude * x / safe).sum(axis=1), -(magnitude * y / safe).sum(axis=1)


def free_arc(
    w: np.ndarray, centres: np.ndarray, radii: np.ndarray, valid: np.ndarray, robot_radius: np.ndarray, speed: float
) -> np.ndarray:
    """Arc length [m] the disc drives at (``speed``, w) within 1 s before it touches a sensed obstacle."""
    zero = np.zeros(len(w))
    alpha = unicycle_contact(zero, zero, zero, np.full(len(w), speed), w, 1.0, centres, radii, robot_radius, valid)
    return speed * np.where(alpha < np.inf, alpha, 1.0)


def apf_force(
    goal: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    valid: np.ndarray,
    robot_radius: np.ndarray,
    cfg: APFConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """F_att + F_rep (N,) x 2 in the robot frame for goals (N, 2) and sensed obstacles (N, M)."""
    distance = np.hypot(goal[:, 0], goal[:, 1])
    scale = cfg.k_att * np.minimum(1.0, cfg.d_star / np.maximum(distance, 1e-12))
    rx, ry = repulsion(centres[..., 0], centres[..., 1], radii, valid, robot_radius, cfg.k_rep, cfg.rho0, cfg)
    return scale * goal[:, 0] + rx, scale * goal[:, 1] + ry
