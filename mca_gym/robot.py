"""Unicycle kinematics with the offset control point P_t (limit_cycle_mca.md section 1).

Pure functions of floats, no state. Pose is (x [m], y [m], theta [rad]); commands are the
forward speed v [m/s] and the angular speed w [rad/s]; world frame x right, y up, angles
counter-clockwise.

Model::

    x_dot = v cos(theta),  y_dot = v sin(theta),  theta_dot = w

The offset point P_t sits l1 ahead of the axle and l2 to its left; its velocity is
``M(theta) @ [v, w]`` with ``det M = l1``, so it can be steered exactly iff ``l1 != 0``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

Pose = tuple[float, float, float]

SMALL_TURN = 1e-9
"""Below this |w dt| [rad] the arc is integrated as a straight segment (avoids 0/0)."""


@njit(cache=True)
def wrap_angle(angle: float) -> float:
    """Map an angle [rad] to (-pi, pi]."""
    wrapped = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if wrapped == -math.pi else wrapped


@njit(cache=True, error_model="numpy")
def unicycle_displacement(theta: float, v: float, w: float, dt: float) -> tuple[float, float]:
    """Exact displacement [m] of the centre over dt [s] at constant (v, w) from heading theta.

    The path is a circular arc of radius v/w; the chord is returned, so a body moved along it
    at constant velocity ends exactly on the unicycle's solution.
    """
    turn = w * dt
    if abs(turn) < SMALL_TURN:
        mid = theta + 0.5 * turn
        return v * dt * math.cos(mid), v * dt * math.sin(mid)
    radius = v / w
    return (
        radius * (math.sin(theta + turn) - math.sin(theta)),
        radius * (math.cos(theta) - math.cos(theta + turn)),
    )


@njit(cache=True, error_model="numpy")
def arc_sagitta(v: float, w: float, h: float) -> float:
    """Largest distance [m] of the arc driven at (v, w), w != 0, for h [s] from its chord.

    Beyond a half turn it is the arc's diameter.
    """
    rho = abs(v / w)
    turn = abs(w * h)
    return rho * (1.0 - math.cos(0.5 * turn)) if turn <= math.pi else 2.0 * rho


def unicycle_step(pose: Pose, v: float, w: float, dt: float) -> Pose:
    """Exact unicycle pose after dt [s] at constant (v [m/s], w [rad/s]); theta is not wrapped."""
    x, y, theta = pose
    dx, dy = unicycle_displacement(theta, v, w, dt)
    return x + dx, y + dy, theta + w * dt


def euler_step(pose: Pose, v: float, w: float, dt: float) -> Pose:
    """Explicit-Euler unicycle step (the teaching code's ode1 solver)."""
    x, y, theta = pose
    return x + v * math.cos(theta) * dt, y + v * math.sin(theta) * dt, theta + w * dt


def offset_point(pose: Pose, l1: float, l2: float = 0.0) -> tuple[float, float]:
    """Position [m] of P_t, l1 [m] ahead of the centre and l2 [m] to its left."""
    x, y, theta = pose
    return body_point(x, y, math.cos(theta), math.sin(theta), l1, l2)


@njit(cache=True)
def body_point(x: float, y: float, c: float, s: float, l1: float, l2: float) -> tuple[float, float]:
    """:func:`offset_point` of the pose at (x, y) [m] with heading (cos, sin) = (c, s): a point of the body frame."""
    return x + l1 * c - l2 * s, y + l1 * s + l2 * c


def offset_jacobian(theta: float, l1: float, l2: float = 0.0) -> np.ndarray:
    """M(theta) with [x_Pt_dot, y_Pt_dot] = M @ [v, w]; det M = l1."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -l1 * s - l2 * c], [s, l1 * c - l2 * s]])


def offset_jacobian_inverse(theta: float, l1: float, l2: float = 0.0) -> np.ndarray:
    """M(theta)^-1, mapping a desired velocity of P_t [m/s] to (v, w).

    Raises:
        ValueError: if l1 == 0: a point on the wheel axle cannot be steered in every direction.
    """
    if l1 == 0.0 or not math.isfinite(l1):
        raise ValueError(
            f"offset_jacobian_inverse needs l1 != 0 (got l1={l1}): M(theta) has det = l1, so a "
            "control point on the wheel axle is not steerable; place P_t ahead of the axle (l1 > 0)"
        )
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c - (l2 / l1) * s, s + (l2 / l1) * c], [-s / l1, c / l1]])


@njit(cache=True)
def rate_limit(current: float, target: float, max_rate: float, dt: float) -> float:
    """Move ``current`` toward ``target`` by at most ``max_rate * dt``."""
    step = max_rate * dt
    return current + min(max(target - current, -step), step)


@njit(cache=True)
def limit_command(
    v_prev: float,
    w_prev: float,
    v_cmd: float,
    w_cmd: float,
    dt: float,
    v_max: float,
    w_max: float,
    a_max: float,
    alpha_max: float,
) -> tuple[float, float]:
    """Saturate a command to v in [0, v_max], |w| <= w_max, then apply acceleration limits.

    The same limits apply to every policy, so learned and scripted controllers compete on the
    same robot. Compiled: the single env calls it per step, the batched core's ``drive`` per world.
    """
    v = min(max(v_cmd, 0.0), v_max)
    w = min(max(w_cmd, -w_max), w_max)
    return rate_limit(v_prev, v, a_max, dt), rate_limit(w_prev, w, alpha_max, dt)
