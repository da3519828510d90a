"""Controller 1: attraction to the target through the offset point P_t (limit_cycle_mca.md section 2).

Pure functions of geometry. Pose (x, y, theta) [m, m, rad], target (x, y) [m], commands
(v [m/s], w [rad/s]). The robot never reverses (v >= 0), and every command is saturated so that
the Lyapunov function V1 = |e|^2 / 2 of the P_t error e = P_t - T never increases:

* desired P_t velocity u_P = -K(d) e with the distance-adaptive gain K(d) = v_max / sqrt(d^2 + eps^2)
  (spec 2.3 step 3), so P_t moves at about v_max far away and slows linearly near the target;
* (v, w) = M(theta)^-1 u_P, then scaled uniformly by sigma = min(1, v_max/|v|, w_max/|w|): a
  positive factor keeps the direction of P_t's velocity, so V1_dot = -sigma K |e|^2 < 0
  (spec 2.3 step 2);
* when the target is behind (M^-1 asks for v < 0), the robot turns in place at w_max toward it:
  P_t then moves along n = (-sin theta, cos theta) and V1_dot = -l1 w_max |e . n| <= 0. This
  replaces the spec's reversing, which the env forbids. Exact for l2 = 0 (the default); with
  l2 != 0 the unsaturated law is still exact (e_dot = -K e), the in-place turn is not proven.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mca_gym import validation as check
from mca_gym.robot import Pose, body_point, offset_point


@dataclass(frozen=True)
class AttractionConfig:
    """Gains of the attraction controllers."""

    l1: float = 0.1
    """P_t ahead of the axle [m]; below the goal radius so the centre enters the goal region."""
    l2: float = 0.0
    """P_t to the left of the axle [m]."""
    eps: float = 0.1
    """Distance-adaptive gain softening [m]: K(d) = v_max / sqrt(d^2 + eps^2)."""
    kp: float = 1.0
    """PID variant: proportional gain on the P_t error [1/s]."""
    ki: float = 0.05
    """PID variant: integral gain [1/s^2]."""
    kd: float = 0.1
    """PID variant: derivative gain [-]."""
    integral_limit: float = 2.0
    """PID variant: anti-windup bound on each component of the error integral [m s]."""

    def __post_init__(self) -> None:
        gains = dict.fromkeys(("kp", "ki", "kd", "integral_limit"), check.NON_NEGATIVE)
        check.fields(self, {"l1": check.SCALE, "l2": check.COORDINATE, "eps": check.SCALE, **gains})


@dataclass(frozen=True)
class PIDState:
    """Memory of the PID attraction variant: error integral and previous error [m s, m]."""

    integral: tuple[float, float] = (0.0, 0.0)
    previous: tuple[float, float] | None = None


def lyapunov_attraction(pose: Pose, target: tuple[float, float], cfg: AttractionConfig) -> float:
    """V1 = |P_t - T|^2 / 2 [m^2]."""
    px, py = offset_point(pose, cfg.l1, cfg.l2)
    return 0.5 * ((px - target[0]) ** 2 + (py - target[1]) ** 2)


@njit(cache=True, error_model="numpy")
def point_velocity(
    theta: float, ux: float, uy: float, v_max: float, w_max: float, l1: float, l2: float
) -> tuple[float, float]:
    """(v, w) that give P_t (l1 ahead, l2 left [m]) the velocity (ux, uy) [m/s], saturated, direction kept.

    Implements M(theta)^-1, the uniform saturation, and the in-place turn when v would be < 0.
    """
    c, s = math.cos(theta), math.sin(theta)
    lateral = -s * ux + c * uy  # component along n = (-sin, cos)
    v = c * ux + s * uy + (l2 / l1) * lateral
    w = lateral / l1
    if v < 0.0:
        return 0.0, math.copysign(w_max, w) if w != 0.0 else w_max
    sigma = min(1.0, v_max / v if v > 0 else 1.0, w_max / abs(w) if w != 0 else 1.0)
    return sigma * v, sigma * w


def point_velocity_command(
    theta: float, ux: float, uy: float, v_max: float, w_max: float, cfg: AttractionConfig
) -> tuple[float, float]:
    """:func:`point_velocity` with the offsets of ``cfg``."""
    return point_velocity(theta, ux, uy, v_max, w_max, cfg.l1, cfg.l2)


@njit(cache=True, error_model="numpy")
def lyapunov_attraction_law(
    x: float, y: float, theta: float, tx: float, ty: float, v_max: float, w_max: float, l1: float, l2: float, eps: float
) -> tuple[float, float, float]:
    """Lyapunov attraction of the pose (x, y, theta) to (tx, ty): u = -K(d) M^-1 e, saturated. Returns (v, w, V1)."""
    px, py = body_point(x, y, math.cos(theta), math.sin(theta), l1, l2)  # P_t
    ex, ey = px - tx, py - ty
    gain = v_max / math.sqrt(ex * ex + ey * ey + eps * eps)
    v, w = point_velocity(theta, -gain * ex, -gain * ey, v_max, w_max, l1, l2)
    return v, w, 0.5 * (ex * ex + ey * ey)


def lyapunov_attraction_command(
    pose: Pose, target: tuple[float, float], v_max: float, w_max: float, cfg: AttractionConfig
) -> tuple[float, float, float]:
    """Lyapunov attraction u = -K(d) M^-1 e, saturated. Returns (v, w, V1)."""
    x, y, theta = pose
    return lyapunov_attraction_law(x, y, theta, target[0], target[1], v_max, w_max, cfg.l1, cfg.l2, cfg.eps)


@njit(cache=True, error_model="numpy")
def pid_attraction_law(
    x: float,
    y: float,
    theta: float,
    tx: float,
    ty: float,
    memory: np.ndarray,
    dt: float,
    v_max: float,
    w_max: float,
    gains: tuple[float, float, float, float, float, float],
) -> tuple[float, float, float]:
    """PID attraction of the pose to (tx, ty), updating ``memory`` in place. Returns (v, w, V1).

    ``memory``: (5,) error integral x, y [m s], previous error x, y [m], and 1.0 once there is a
    previous error (0.0 at the start). ``gains``: (l1, l2, kp, ki, kd, integral limit).
    """
    l1, l2, kp, ki, kd, lim = gains
    px, py = body_point(x, y, math.cos(theta), math.sin(theta), l1, l2)  # P_t
    ex, ey = px - tx, py - ty
    ix = min(max(memory[0] + ex * dt, -lim), lim)
    iy = min(max(memory[1] + ey * dt, -lim), lim)
    dx, dy = (0.0, 0.0) if memory[4] == 0.0 else ((ex - memory[2]) / dt, (ey - memory[3]) / dt)
    ux = -(kp * ex + ki * ix + kd * dx)
    uy = -(kp * ey + ki * iy + kd * dy)
    v, w = point_velocity(theta, ux, uy, v_max, w_max, l1, l2)
    memory[0], memory[1], memory[2], memory[3], memory[4] = ix, iy, ex, ey, 1.0
    return v, w, 0.5 * (ex * ex + ey * ey)


def pid_gains(cfg: AttractionConfig) -> tuple[float, float, float, float, float, float]:
    """The ``gains`` argument of :func:`pid_attraction_law`."""
    return cfg.l1, cfg.l2, cfg.kp, cfg.ki, cfg.kd, cfg.integral_limit


def pid_attraction_command(
    pose: Pose,
    target: tuple[float, float],
    state: PIDState,
    dt: float,
    v_max: float,
    w_max: float,
    cfg: AttractionConfig,
) -> tuple[float, float, float, PIDState]:
    """PID attraction of the report's section 2 on the same P_t error: u_P = -(Kp e + Ki int e + Kd de/dt).

    Same saturation and interface as the Lyapunov law; no Lyapunov guarantee (the integral and
    derivative terms can point P_t away from the target). Returns (v, w, V1, new state).
    """
    previous = (0.0, 0.0, 0.0) if state.previous is None else (*state.previous, 1.0)
    memory = np.array([*state.integral, *previous])
    x, y, theta = pose
    v, w, lyapunov = pid_attraction_law(x, y, theta, target[0], target[1], memory, dt, v_max, w_max, pid_gains(cfg))
    ix, iy, ex, ey, _ = memory.tolist()
    return v, w, lyapunov, PIDState((ix, iy), (ex, ey))
