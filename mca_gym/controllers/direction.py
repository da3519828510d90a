"""Rule 4 of the supervisor (``mca_gym.controllers.supervisor``): on which side to pass a cluster.

Pure functions of the sensed geometry (spec 4.3, 4.5). :func:`shortest_side` is the default
``direction_rule="shortest-side"``: the side on which the shortest path among everything sensed so
far passes the obstacle. :func:`extent_side` is ``"visible-extent"``, the purely local rule and the
fallback when the sensed map shows no way through. Both return ``CLOCKWISE`` or
``COUNTER_CLOCKWISE`` (``mca_gym.controllers.limit_cycle``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mca_gym.controllers.limit_cycle import CLOCKWISE, COUNTER_CLOCKWISE, avoidance_sign
from mca_gym.planning.shortest_path import shortest_path
from mca_gym.robot import wrap_angle


def shortest_side(
    robot: tuple[float, float],
    goal: tuple[float, float],
    chosen: int,
    obstacles: list[tuple[float, float, float]],
    radii: list[tuple[float, float]],
    blocked: np.ndarray,
    point_clearance: float,
) -> int | None:
    """Rule 4, ``shortest-side``: the side on which the shortest sensed-map path passes ``chosen``.

    The map is everything seen so far: the safety discs of the remembered obstacles and the
    unexplained returns inflated by M_s. None if that map shows no way through.
    """
    circles = [(ox, oy, r_c) for (ox, oy, _), (r_c, _) in zip(obstacles, radii, strict=True)]
    if len(blocked):
        # Thinned to a 0.5 m grid within 4 m: discs of radius >= 0.25 m on it still close every
        # gap of a wall line, and the query stays at a few dozen circles.
        near = blocked[np.hypot(blocked[:, 0] - robot[0], blocked[:, 1] - robot[1]) < 4.0]
        cells = np.unique(np.round(near / 0.5), axis=0) * 0.5
        circles += [(px, py, max(point_clearance, 0.3)) for px, py in cells]
    arr = np.array(circles, dtype=float)
    # a disc the robot or the goal already stands in is shrunk to exclude it: the query stays posed
    reach = np.minimum(
        np.hypot(arr[:, 0] - robot[0], arr[:, 1] - robot[1]), np.hypot(arr[:, 0] - goal[0], arr[:, 1] - goal[1])
    )
    arr[:, 2] = np.maximum(np.minimum(arr[:, 2], reach - 1e-3), 1e-3)
    path = shortest_path(robot, goal, arr, 0.0)
    if not path.feasible or len(path.points) < 2:
        return None
    pts = path.points
    ox, oy, _ = obstacles[chosen]
    k = int(np.argmin(np.hypot(pts[:, 0] - ox, pts[:, 1] - oy)))
    a, b = (pts[k], pts[k + 1]) if k + 1 < len(pts) else (pts[k - 1], pts[k])
    cross = (b[0] - a[0]) * (oy - a[1]) - (b[1] - a[1]) * (ox - a[0])
    # obstacle on the right of the path: it is passed clockwise
    return CLOCKWISE if cross < 0.0 else COUNTER_CLOCKWISE


def extent_side(
    robot: tuple[float, float], goal: tuple[float, float], members: list[tuple[float, float, float]], r_cs: list[float]
) -> int:
    """Rule 4, ``visible-extent``: the side where the cluster's safety circles extend less from the goal line.

    ``members``: the cluster's obstacles (x, y, r) [m]; ``r_cs``: their limit-cycle radii R_c [m].
    """
    circles = np.array(members, dtype=float).reshape(-1, 3)
    take = np.ones(len(circles), dtype=bool)
    return extent_direction(robot[0], robot[1], goal[0], goal[1], circles, np.array(r_cs, dtype=float), take)


@njit(cache=True, error_model="numpy")
def extent_direction(
    x: float, y: float, gx: float, gy: float, circles: np.ndarray, r_cs: np.ndarray, take: np.ndarray
) -> int:
    """:func:`extent_side` of the robot at (x, y) and the goal (gx, gy) for the ``take`` rows of ``circles``.

    ``circles``: (n, 3) x, y, r [m]; ``r_cs``: (n,) R_c [m]; ``take``: (n,) bool, the cluster's members.
    """
    if take.sum() == 1:
        j = np.flatnonzero(take)[0]
        return avoidance_sign(x, y, circles[j, 0], circles[j, 1], gx, gy)
    base = math.atan2(gy - y, gx - x)
    left = right = -math.inf
    for j in range(len(circles)):
        if not take[j]:
            continue
        ox, oy, r_c = circles[j, 0], circles[j, 1], r_cs[j]
        d = math.hypot(ox - x, oy - y)
        bearing = wrap_angle(math.atan2(oy - y, ox - x) - base)
        half = math.pi / 2 if d <= r_c else math.asin(r_c / d)
        left, right = max(left, bearing + half), max(right, half - bearing)
    # passing left of the cluster means turning around it clockwise
    return CLOCKWISE if left <= right else COUNTER_CLOCKWISE
