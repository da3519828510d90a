"""The observation of one world and of N worlds, compiled: one formula for ``Sensors`` and ``BatchSensors``.

:func:`observe_worlds` writes the layout of :mod:`mca_gym.sensors` for the selected rows of a batch
of worlds; the single env calls it on a batch of one, so the two paths give the same bits.
Everything is exact geometry (ray-circle and ray-box intersections, no ray marching) in float64,
rounded once into the float32 observation.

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
    """The constants :func:`observe_worlds` reads, packed in its order (float64 array)."""
    reach = sensor.lidar_range * (1.0 + _RANGE_SLACK) + _RANGE_SLACK
    return np.array(
        [sensor.goal_range, 1.0 / robot.v_max, 1.0 / robot.w_max, sensor.radius_scale, sensor.position_scale,
         sensor.lidar_range, reach, sensor.slot_range, 0.0 if sensor.gap_range is None else 1.0 / sensor.gap_range],
    )  # fmt: skip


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
    """Write the observation of each world in ``rows`` into its row of ``obs``, in place.

    One loop over the rows, every array indexed by row inside it: a per-row function call taking
    the rows' arrays costs numba a reference count per array and call, more than half the work.

    Args:
        obs: (N, D) float32; the selected rows are zeroed first, entries past the lidar (and the
            slots' gaps, with ``gap_range``) left zero.
        nearest: (N,) written for the rows: distance to the nearest obstacle surface [m] (inf: none).
        goal_distance: (N,) written for the rows [m].
        rows: (R,) int64 row indices.
        pose: (N, 3) x [m], y [m], heading [rad].
        v: (N,) forward speed [m/s].
        w: (N,) angular speed [rad/s].
        goal: (N, 2) goal [m].
        bounds: (N, 4) arena x0, y0, x1, y1 [m].
        robot_radius: (N,) [m].
        centres: (N, M, 2) circle centres [m].
        radii: (N, M) circle radii [m].
        valid: (N, M) which circles exist (the rest is padding).
        beams: (2, B) beam unit vectors in the robot frame.
        constants: :func:`scales`.
        n_slots: obstacle slots k.
    """
    goal_range, inv_v, inv_w, radius_scale, position_scale, lidar_range, reach, slot_range, inv_gap = constants
    n_circles, n_beams = radii.shape[1], beams.shape[1]
    surface = np.empty(n_circles)
    order = np.empty(max(n_slots, 1), dtype=np.int64)
    rays = np.empty((3, n_beams))  # per beam: range, world-frame direction x, y
    lidar_start = 6 + 4 * n_slots
    for n in rows:
        obs[n, :] = 0.0
        x, y = pose[n, 0], pose[n, 1]
        c, s = math.cos(pose[n, 2]), math.sin(pose[n, 2])
        gx, gy = goal[n, 0] - x, goal[n, 1] - y
        distance = math.hypot(gx, gy)
        goal_distance[n] = distance
        obs[n, 0] = min(distance / goal_range, 1.0)
        if distance > 0.0:
            obs[n, 1] = (c * gx + s * gy) / distance
            obs[n, 2] = (c * gy - s * gx) / distance
        else:
            obs[n, 1] = 1.0
        obs[n, 3] = v[n] * inv_v
        obs[n, 4] = w[n] * inv_w
        obs[n, 5] = robot_radius[n] / radius_scale

        closest = math.inf
        for i in range(n_circles):
            if valid[n, i]:
                rx, ry, r = centres[n, i, 0] - x, centres[n, i, 1] - y, radii[n, i]
                # (|p|^2 - r^2) + r^2, not |p|^2: the rounding every published observation was made with
                surface[i] = math.sqrt((rx * rx + ry * ry - r * r) + r * r) - r
                closest = min(closest, surface[i])
            else:
                surface[i] = math.inf
        nearest[n] = closest

        x0, y0, x1, y1 = bounds[n, 0], bounds[n, 1], bounds[n, 2], bounds[n, 3]
        for j in range(n_beams):
            dx = c * beams[0, j] - s * beams[1, j]  # beam direction in the world frame
            dy = s * beams[0, j] + c * beams[1, j]
            rays[1, j], rays[2, j] = dx, dy
            # the 1e-300 shift keeps an axis-aligned beam from dividing by zero, changing nothing else;
            # inside the arena the positive wall range is ahead, and the nearer axis is hit first
            inv_x, inv_y = 1.0 / (dx + 1e-300), 1.0 / (dy + 1e-300)
            rays[0, j] = min(max((x0 - x) * inv_x, (x1 - x) * inv_x), max((y0 - y) * inv_y, (y1 - y) * inv_y))
        for i in range(n_circles):
            if not surface[i] <= reach:  # a farther circle cannot lower a clipped range
                continue
            rx, ry, r = centres[n, i, 0] - x, centres[n, i, 1] - y, radii[n, i]
            offset_sq = rx * rx + ry * ry - r * r  # |p|^2 - r^2
            tangent = math.sqrt(max(offset_sq, 0.0))
            # every beam is tested: cheaper than finding the few within asin(r / d) of the bearing
            # (two transcendental calls per circle), and the test below is exact for the others
            for j in range(n_beams):
                along = rx * rays[1, j] + ry * rays[2, j]  # projection of the centre on the beam
                # ahead iff the projection exceeds the tangent length; the nearer root of |t d - p| = r
                if along >= tangent:
                    rays[0, j] = min(rays[0, j], along - math.sqrt(max(along * along - offset_sq, 0.0)))
        for j in range(n_beams):
            obs[n, lidar_start + j] = min(max(rays[0, j], 0.0), lidar_range) * (1.0 / lidar_range)

        filled = 0  # the k nearest circles within the slot range, ties in index order (a stable sort)
        for i in range(n_circles):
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
            rx, ry = centres[n, i, 0] - x, centres[n, i, 1] - y
            obs[n, 6 + 4 * q] = (rx * c + ry * s) / position_scale  # centre in the robot frame
            obs[n, 7 + 4 * q] = (ry * c - rx * s) / position_scale
            obs[n, 8 + 4 * q] = radii[n, i] / radius_scale
            obs[n, 9 + 4 * q] = 1.0
        if inv_gap > 0.0:  # each slot's surface gap to the nearest other circle within the slot range
            for q in range(filled):
                i = order[q]
                gap = math.inf
                for j in range(n_circles):
                    if j != i and surface[j] <= slot_range:  # padding reads inf
                        d = math.hypot(centres[n, j, 0] - centres[n, i, 0], centres[n, j, 1] - centres[n, i, 1])
                        gap = min(gap, d - radii[n, i] - radii[n, j])
                obs[n, lidar_start + n_beams + q] = min(max(gap * inv_gap, -1.0), 1.0)


@njit(cache=True, error_model="numpy")
def observe_world(
    out: np.ndarray,
    x: float,
    y: float,
    theta: float,
    v: float,
    w: float,
    goal: np.ndarray,
    bounds: np.ndarray,
    robot_radius: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    valid: np.ndarray,
    beams: np.ndarray,
    constants: np.ndarray,
    n_slots: int,
    state: np.ndarray,
) -> tuple[float, float]:
    """:func:`observe_worlds` for one world, its pose and speeds as numbers; returns (nearest, goal distance) [m].

    ``out``: (D,) float32. ``goal`` (1, 2), ``bounds`` (1, 4), ``robot_radius`` (1,), ``centres``
    (1, M, 2), ``radii`` and ``valid`` (1, M): the world as a batch of one. ``state``: (1, 7)
    float64 scratch (pose, v, w, then the two distances).
    """
    state[0, 0], state[0, 1], state[0, 2], state[0, 3], state[0, 4] = x, y, theta, v, w
    observe_worlds(
        out.reshape(1, out.shape[0]), state[:, 5], state[:, 6], np.zeros(1, dtype=np.int64), state[:, :3],
        state[:, 3], state[:, 4], goal, bounds, robot_radius, centres, radii, valid, beams, constants, n_slots,
    )  # fmt: skip
    return state[0, 5], state[0, 6]
