"""The observation of one world and of N worlds, compiled: one formula for ``Sensors`` and ``BatchSensors``.

:func:`observe_world` writes the layout of :mod:`mca_gym.sensors` for one robot pose; the single
env calls it directly and :func:`observe_worlds` calls it for each selected row of a batch, so the
two paths give the same bits. Everything is exact geometry (ray-circle and ray-box intersections,
no ray marching) in float64, rounded once into the float32 observation.

Compiled with numba (``cache=True``: the machine code is kept beside the module after the first
import, so later processes load it instead of compiling).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mca_gym.config import RobotConfig, SensorConfig

_RANGE_SLACK = 1e-9
"""Relative and absolute slack [m] on the lidar range when a circle is tested for reach, so a circle
whose surface lies at the range itself is never skipped by rounding."""


def scales(sensor: SensorConfig, robot: RobotConfig) -> np.ndarray:
    """The constants :func:`observe_world` reads, packed in its order (float64 array)."""
    reach = sensor.lidar_range * (1.0 + _RANGE_SLACK) + _RANGE_SLACK
    return np.array(
        [sensor.goal_range, 1.0 / robot.v_max, 1.0 / robot.w_max, sensor.radius_scale, sensor.position_scale,
         sensor.lidar_range, reach, sensor.slot_range],
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def observe_world(
    out: np.ndarray,
    x: float,
    y: float,
    theta: float,
    v: float,
    w: float,
    goal_x: float,
    goal_y: float,
    bounds: np.ndarray,
    robot_radius: float,
    centres: np.ndarray,
    radii: np.ndarray,
    valid: np.ndarray,
    beams: np.ndarray,
    constants: np.ndarray,
    n_slots: int,
    surface: np.ndarray,
    order: np.ndarray,
    rays: np.ndarray,
) -> tuple[float, float]:
    """Write one observation into ``out`` (zeroed, float32); returns (nearest surface [m], goal distance [m]).

    Args:
        out: (D,) float32, all zero on entry; entries past the lidar are left alone.
        x: position x [m].
        y: position y [m].
        theta: heading [rad].
        v: forward speed [m/s].
        w: angular speed [rad/s].
        goal_x: goal x [m].
        goal_y: goal y [m].
        bounds: (4,) arena x0, y0, x1, y1 [m].
        robot_radius: [m].
        centres: (M, 2) circle centres [m].
        radii: (M,) circle radii [m].
        valid: (M,) which circles exist (the rest is padding).
        beams: (2, B) beam unit vectors in the robot frame.
        constants: :func:`scales`.
        n_slots: obstacle slots k.
        surface: (M,) scratch.
        order: (max(k, 1),) int64 scratch.
        rays: (3, B) scratch (ranges, world-frame directions).
    """
    goal_range, inv_v, inv_w, radius_scale, position_scale, lidar_range, reach, slot_range = constants
    c, s = math.cos(theta), math.sin(theta)
    gx, gy = goal_x - x, goal_y - y
    goal_distance = math.hypot(gx, gy)
    out[0] = min(goal_distance / goal_range, 1.0)
    if goal_distance > 0.0:
        out[1] = (c * gx + s * gy) / goal_distance
        out[2] = (c * gy - s * gx) / goal_distance
    else:
        out[1] = 1.0
    out[3] = v * inv_v
    out[4] = w * inv_w
    out[5] = robot_radius / radius_scale

    nearest = math.inf
    for i in range(len(radii)):
        if valid[i]:
            rx, ry, r = centres[i, 0] - x, centres[i, 1] - y, radii[i]
            # (|p|^2 - r^2) + r^2, not |p|^2: the rounding every published observation was made with
            surface[i] = math.sqrt((rx * rx + ry * ry - r * r) + r * r) - r
            nearest = min(nearest, surface[i])
        else:
            surface[i] = math.inf

    x0, y0, x1, y1 = bounds[0], bounds[1], bounds[2], bounds[3]
    n_beams = beams.shape[1]
    ranges, dir_x, dir_y = rays[0], rays[1], rays[2]
    for j in range(n_beams):
        dx = c * beams[0, j] - s * beams[1, j]  # beam direction in the world frame
        dy = s * beams[0, j] + c * beams[1, j]
        dir_x[j], dir_y[j] = dx, dy
        # the 1e-300 shift keeps an axis-aligned beam from dividing by zero, changing nothing else;
        # inside the arena the positive wall range is ahead, and the nearer axis is hit first
        inv_x, inv_y = 1.0 / (dx + 1e-300), 1.0 / (dy + 1e-300)
        ranges[j] = min(max((x0 - x) * inv_x, (x1 - x) * inv_x), max((y0 - y) * inv_y, (y1 - y) * inv_y))
    for i in range(len(radii)):
        if not surface[i] <= reach:  # a farther circle cannot lower a clipped range
            continue
        rx, ry, r = centres[i, 0] - x, centres[i, 1] - y, radii[i]
        offset_sq = rx * rx + ry * ry - r * r  # |p|^2 - r^2
        tangent = math.sqrt(max(offset_sq, 0.0))
        # every beam is tested: cheaper than finding the few within asin(r / d) of the bearing
        # (two transcendental calls per circle), and the test below is exact for the others
        for j in range(n_beams):
            along = rx * dir_x[j] + ry * dir_y[j]  # projection of the centre on the beam
            # ahead iff the projection exceeds the tangent length; the nearer root of |t d - p| = r
            if along >= tangent:
                ranges[j] = min(ranges[j], along - math.sqrt(max(along * along - offset_sq, 0.0)))
    lidar_start = 6 + 4 * n_slots
    for j in range(n_beams):
        out[lidar_start + j] = min(max(ranges[j], 0.0), lidar_range) * (1.0 / lidar_range)

    filled = 0  # the k nearest circles within the slot range, ties in index order (a stable sort)
    for i in range(len(radii)):
        if surface[i] > slot_range or n_slots == 0:
            continue
        if filled < n_slots:
            p = filled
            filled += 1
        elif surface[order[n_slots - 1]] > surface[i]:
            p = n_slots - 1
        else:
            continue
        while p > 0 and surface[order[p - 1]] > surface[i]:
            order[p] = order[p - 1]
            p -= 1
        order[p] = i
    for q in range(filled):
        i = order[q]
        rx, ry = centres[i, 0] - x, centres[i, 1] - y
        out[6 + 4 * q] = (rx * c + ry * s) / position_scale  # centre in the robot frame
        out[7 + 4 * q] = (ry * c - rx * s) / position_scale
        out[8 + 4 * q] = radii[i] / radius_scale
        out[9 + 4 * q] = 1.0
    return nearest, goal_distance


@njit(cache=True, error_model="numpy")
def observe_worlds(
    obs: np.ndarray,
    nearest: np.ndarray,
    goal_distance: np.ndarray,
    rows: np.ndarray,
    pose: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    goal: np.ndarray,
    bounds: np.ndarray,
    robot_radius: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    valid: np.ndarray,
    beams: np.ndarray,
    constants: np.ndarray,
    n_slots: int,
) -> None:
    """:func:`observe_world` for the rows ``rows`` of a batch, in place: obs (N, D) rows zeroed first.

    pose (N, 3); v, w (N,); goal (N, 2); bounds (N, 4); robot_radius (N,); centres (N, M, 2);
    radii, valid (N, M); nearest, goal_distance (N,) [m] written for those rows.
    """
    surface = np.empty(radii.shape[1])
    order = np.empty(max(n_slots, 1), dtype=np.int64)
    rays = np.empty((3, beams.shape[1]))
    for n in rows:
        obs[n, :] = 0.0
        nearest[n], goal_distance[n] = observe_world(
            obs[n], pose[n, 0], pose[n, 1], pose[n, 2], v[n], w[n], goal[n, 0], goal[n, 1], bounds[n],
            robot_radius[n], centres[n], radii[n], valid[n], beams, constants, n_slots, surface, order, rays,
        )  # fmt: skip
