"""Controller 2: obstacle avoidance along limit cycles (limit_cycle_mca.md section 3).

Pure functions of geometry. With (x_s, y_s) the robot position relative to the obstacle centre,
q = R_c^2 - x_s^2 - y_s^2 and s = +1 clockwise, -1 counter-clockwise (spec 3.1)::

    x_s_dot =  s y_s + mu x_s q
    y_s_dot = -s x_s + mu y_s q          (polar: r_dot = mu r (R_c^2 - r^2), phi_dot = -s)

so r = R_c is the unique stable limit cycle for mu > 0. The robot follows the field's direction
theta_d with the orientation law w = theta_d_dot + K_p theta_e (spec 3.3), where theta_d_dot is
the *exact* derivative along the robot's motion (spec 3.3 proposal), and V2 = theta_e^2 / 2
decays as V2_dot = -2 K_p V2.

mu is not scale-free (units 1/(m^2 s)); it is set from the dimensionless ``mu_rc2`` = mu R_c^2
so one setting serves robots of 0.1 m and 0.8 m alike (spec section 6 proposal: 1-5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from mca_gym import validation as check
from mca_gym.robot import Pose, wrap_angle

CLOCKWISE = 1
"""Direction s of a clockwise limit cycle."""
COUNTER_CLOCKWISE = -1
"""Direction s of a counter-clockwise limit cycle."""

_jit = njit(cache=True, error_model="numpy")


@dataclass(frozen=True)
class LimitCycleConfig:
    """Avoidance controller parameters."""

    safety_margin: float = 0.2
    """M_s [m]: R_c = r + R_R + M_s (spec 3.4)."""
    influence_margin: float = 0.3
    """xi [m]: influence radius R_I = R_c + xi (spec 3.4)."""
    mu_rc2: float = 2.0
    """mu R_c^2 [1/s], the radial convergence rate on the scale of the circle."""
    k_p: float = 5.0
    """Orientation gain K_p [1/s]; K_p dt < 1 keeps the discrete loop from overshooting."""
    escape_rate: float = 0.3
    """Growth of R_c once past the obstacle (x' > 0), [m/s] (template: 0.03 m per 0.1 s step)."""
    min_speed_ratio: float = 0.0
    """v = v_max max(cos theta_e, ratio): slow down while the heading error is large; at 0 the
    robot turns in place rather than drive on while facing more than 90 degrees off the field."""

    def __post_init__(self) -> None:
        margins = dict.fromkeys(("safety_margin", "influence_margin", "escape_rate"), check.NON_NEGATIVE)
        gains = dict.fromkeys(("mu_rc2", "k_p"), check.SCALE)
        check.fields(self, {**margins, **gains, "min_speed_ratio": check.PROBABILITY})


def circle_radii(obstacle_radius: float, robot_radius: float, cfg: LimitCycleConfig) -> tuple[float, float]:
    """(R_c, R_I) [m] of an obstacle (spec 3.4)."""
    return radii_of(obstacle_radius, robot_radius, cfg.safety_margin, cfg.influence_margin)


@_jit
def radii_of(
    obstacle_radius: float, robot_radius: float, safety_margin: float, influence_margin: float
) -> tuple[float, float]:
    """:func:`circle_radii` with the margins M_s and xi [m] given: R_c = r + R_R + M_s, R_I = R_c + xi."""
    r_c = obstacle_radius + robot_radius + safety_margin
    return r_c, r_c + influence_margin


@_jit
def field(xs: float, ys: float, r_c: float, mu: float, s: int) -> tuple[float, float]:
    """Limit-cycle vector field at (xs, ys) relative to the centre [m -> m/s]."""
    q = r_c * r_c - xs * xs - ys * ys
    return s * ys + mu * xs * q, -s * xs + mu * ys * q


@_jit
def field_jacobian(xs: float, ys: float, r_c: float, mu: float, s: int) -> tuple[float, float, float, float]:
    """Jacobian (J11, J12, J21, J22) of :func:`field` with respect to (xs, ys)."""
    q = r_c * r_c - xs * xs - ys * ys
    return mu * (q - 2 * xs * xs), s - 2 * mu * xs * ys, -s - 2 * mu * xs * ys, mu * (q - 2 * ys * ys)


@_jit
def desired_heading(xs: float, ys: float, r_c: float, mu: float, s: int) -> float:
    """theta_d = atan2(y_s_dot, x_s_dot) [rad]: only the field's direction is used (spec 3.2)."""
    fx, fy = field(xs, ys, r_c, mu, s)
    return math.atan2(fy, fx)


@_jit
def heading_rate(xs: float, ys: float, theta: float, v: float, r_c: float, mu: float, s: int) -> float:
    """Exact theta_d_dot [rad/s] = (f1 f2_dot - f2 f1_dot) / |f|^2 with f_dot = J_f [v cos, v sin]."""
    fx, fy = field(xs, ys, r_c, mu, s)
    j11, j12, j21, j22 = field_jacobian(xs, ys, r_c, mu, s)
    vx, vy = v * math.cos(theta), v * math.sin(theta)
    fx_dot, fy_dot = j11 * vx + j12 * vy, j21 * vx + j22 * vy
    norm_sq = fx * fx + fy * fy
    if norm_sq < 1e-12:  # the field vanishes only at the unstable focus r = 0
        return 0.0
    return (fx * fy_dot - fy * fx_dot) / norm_sq


@_jit
def limit_cycle_law(
    x: float,
    y: float,
    theta: float,
    cx: float,
    cy: float,
    r_c: float,
    s: int,
    v_max: float,
    w_max: float,
    gains: tuple[float, float, float],
) -> tuple[float, float, float]:
    """Follow the limit cycle of radius r_c [m] around (cx, cy) in direction s from the pose (x, y, theta).

    ``gains``: (mu_rc2, k_p, min_speed_ratio) of :class:`LimitCycleConfig`. Returns (v, w, V2).
    """
    mu_rc2, k_p, min_speed_ratio = gains
    xs, ys = x - cx, y - cy
    mu = mu_rc2 / (r_c * r_c)
    theta_e = wrap_angle(desired_heading(xs, ys, r_c, mu, s) - theta)
    v = v_max * max(math.cos(theta_e), min_speed_ratio)
    w = heading_rate(xs, ys, theta, v, r_c, mu, s) + k_p * theta_e
    return v, min(max(w, -w_max), w_max), 0.5 * theta_e * theta_e


def cycle_gains(cfg: LimitCycleConfig) -> tuple[float, float, float]:
    """The ``gains`` argument of :func:`limit_cycle_law`."""
    return cfg.mu_rc2, cfg.k_p, cfg.min_speed_ratio


def limit_cycle_command(
    pose: Pose,
    centre: tuple[float, float],
    r_c: float,
    s: int,
    v_max: float,
    w_max: float,
    cfg: LimitCycleConfig,
) -> tuple[float, float, float]:
    """Follow the limit cycle of radius r_c [m] around ``centre`` in direction s. Returns (v, w, V2)."""
    x, y, theta = pose
    return limit_cycle_law(x, y, theta, centre[0], centre[1], r_c, s, v_max, w_max, cycle_gains(cfg))


@_jit
def frame_coordinates(px: float, py: float, cx: float, cy: float, tx: float, ty: float) -> tuple[float, float]:
    """(x', y') [m] of (px, py) in the frame of the obstacle centred at (cx, cy), x' toward (tx, ty) (spec 3.5)."""
    alpha = math.atan2(ty - cy, tx - cx)
    dx, dy = px - cx, py - cy
    c, s = math.cos(alpha), math.sin(alpha)
    return c * dx + s * dy, -s * dx + c * dy


def obstacle_frame(
    point: tuple[float, float], centre: tuple[float, float], target: tuple[float, float]
) -> tuple[float, float]:
    """(x', y') [m] of ``point`` in the obstacle frame: origin at the centre, x' toward the target (spec 3.5)."""
    return frame_coordinates(point[0], point[1], centre[0], centre[1], target[0], target[1])


def avoidance_direction(point: tuple[float, float], centre: tuple[float, float], target: tuple[float, float]) -> int:
    """Adouane's direction rule s = sign(y') (spec 4.3): clockwise when the robot is left of the O->T axis.

    Equivalent to Kim & Kim's side-of-line test; y' = 0 (head-on) gives clockwise.
    """
    return avoidance_sign(point[0], point[1], centre[0], centre[1], target[0], target[1])


@_jit
def avoidance_sign(px: float, py: float, cx: float, cy: float, tx: float, ty: float) -> int:
    """:func:`avoidance_direction` of the point (px, py), the centre (cx, cy) and the target (tx, ty) [m]."""
    _, y_prime = frame_coordinates(px, py, cx, cy, tx, ty)
    return CLOCKWISE if y_prime >= 0.0 else COUNTER_CLOCKWISE
