"""The rejection loop of :func:`mca_gym.scenarios.sample_scenario`, compiled (numba).

It draws from the caller's ``numpy.random.Generator`` itself (numba reads and advances the same
bit generator, with NumPy's own formulas for ``random`` and ``integers``), so a seed gives the
same scenarios as the loop written in Python would, and the generator's state afterwards is the
same too. The rules are documented on ``sample_scenario``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from mca_gym.config import GeneratorConfig
from mca_gym.connectivity import connected_verdict

FOUND, UNDECIDED, EXHAUSTED = 1, -1, 0
"""Outcomes of :func:`draw`: a feasible map, a candidate the caller must decide (a disc as wide as
the arena), no feasible map within the tries given."""

TRAP_ARC = (2.0, 3.0)
"""A trap's arc radius, as a multiple of its discs' radius r (drawn uniformly): the pocket inside
the discs has a free radius of r to 2r."""
TRAP_HALF_SPAN = (math.pi / 2, 2 * math.pi / 3)
"""Half the angle a trap's arc spans [rad] (drawn uniformly): 180-240 degrees, open toward the start."""
TRAP_SPACING = 1.5
"""Distance between neighbouring trap discs' centres, as a multiple of r: at most, so they overlap."""


def trap_discs(half_span: float, r: float, arc: float) -> int:
    """How many discs of radius r [m] a trap's arc of radius ``arc`` [m] and half-span [rad] holds.

    The ends are included and neighbouring centres are at most ``TRAP_SPACING`` r apart.
    """
    return 1 + math.ceil(2 * half_span / (2 * math.asin(TRAP_SPACING * r / (2 * arc))))


TRAP_MAX_DISCS = trap_discs(TRAP_HALF_SPAN[1], 1.0, TRAP_ARC[1])
"""The most discs a trap has (10)."""
_trap_discs = njit(cache=True, error_model="numpy")(trap_discs)


def draw(rng: np.random.Generator, cfg: GeneratorConfig, tries: int) -> tuple[int, int, np.ndarray, np.ndarray]:
    """Draw candidates until one is feasible or undecided, for at most ``tries`` candidates.

    Returns (outcome, tries used, start and goal (x, y, theta, gx, gy), obstacles (n, 3)).
    """
    return _draw(rng, *_settings(cfg), int(tries))


@functools.lru_cache(maxsize=256)
def _settings(cfg: GeneratorConfig) -> tuple[float | int | bool, ...]:
    """``cfg`` as the arguments of :func:`_draw`, converted once per config."""
    x0, y0, x1, y1 = (float(b) for b in cfg.bounds)
    return (
        x0, y0, x1, y1, float(cfg.edge_margin), float(cfg.robot_radius + cfg.start_goal_clearance),
        float(cfg.min_start_goal_distance), int(cfg.n_obstacles[0]), int(cfg.n_obstacles[1]),
        float(cfg.radius[0]), float(cfg.radius[1]), bool(cfg.obstruct), float(cfg.cluster_probability),
        float(cfg.robot_radius + cfg.path_clearance), float(cfg.trap_probability),
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def _uniform(rng: np.random.Generator, low: float, high: float) -> float:
    """``rng.uniform(low, high)`` as NumPy computes it: low + (high - low) U[0, 1)."""
    return low + (high - low) * rng.random()


@njit(cache=True, error_model="numpy")
def _crowds_ends(
    cx: float, cy: float, r: float, sx: float, sy: float, gx: float, gy: float, free_radius: float
) -> bool:
    """A disc (cx, cy, r) comes within ``free_radius`` of start (sx, sy) or goal (gx, gy), centre to surface."""
    return min(math.hypot(cx - sx, cy - sy), math.hypot(cx - gx, cy - gy)) < r + free_radius


@njit(cache=True, error_model="numpy")
def _place_trap(
    rng: np.random.Generator,
    obstacles: np.ndarray,
    px: float,
    py: float,
    ux: float,
    uy: float,
    r: float,
    sx: float,
    sy: float,
    gx: float,
    gy: float,
    free_radius: float,
) -> int:
    """Write a trap into ``obstacles[:m]`` and return m, or 0 if a disc comes within ``free_radius`` of start or goal.

    The trap is m overlapping discs of radius r on an arc of radius ``TRAP_ARC`` x r around the
    point (px, py), spanning twice ``TRAP_HALF_SPAN`` symmetrically about the direction (ux, uy) to
    the goal: a cup open toward the start, with the robot's straight line to the goal ending in its
    pocket. Draws the arc's radius, then its half-span.
    """
    arc = r * _uniform(rng, TRAP_ARC[0], TRAP_ARC[1])
    half = _uniform(rng, TRAP_HALF_SPAN[0], TRAP_HALF_SPAN[1])
    m = _trap_discs(half, r, arc)
    heading = math.atan2(uy, ux)
    for j in range(m):
        angle = heading - half + 2 * half * j / (m - 1)
        cx, cy = px + arc * math.cos(angle), py + arc * math.sin(angle)
        if _crowds_ends(cx, cy, r, sx, sy, gx, gy, free_radius):
            return 0
        obstacles[j, 0], obstacles[j, 1], obstacles[j, 2] = cx, cy, r
    return m


@njit(cache=True, error_model="numpy")
def _draw(
    rng: np.random.Generator,
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    margin: float,
    free_radius: float,
    min_distance: float,
    n_low: int,
    n_high: int,
    r_low: float,
    r_high: float,
    obstruct: bool,
    cluster_probability: float,
    inflation: float,
    trap_probability: float,
    tries: int,
) -> tuple[int, int, np.ndarray, np.ndarray]:
    """The loop of ``sample_scenario``; see :func:`draw`."""
    ix, iy = x0 + margin, y0 + margin
    span_ix, span_iy = (x1 - margin) - ix, (y1 - margin) - iy  # as rng.uniform forms them
    span_ax, span_ay = x1 - x0, y1 - y0
    ends = np.empty(5)
    obstacles = np.empty((max(n_high, 1) + (TRAP_MAX_DISCS - 1 if trap_probability > 0.0 else 0), 3))
    for attempt in range(tries):
        u = rng.random(2)
        sx, sy = ix + span_ix * u[0], iy + span_iy * u[1]
        u = rng.random(2)
        gx, gy = ix + span_ix * u[0], iy + span_iy * u[1]
        theta = _uniform(rng, -math.pi, math.pi)
        length = math.hypot(gx - sx, gy - sy)
        if length < min_distance:
            continue
        n = rng.integers(n_low, n_high + 1)
        target = n  # a trap's discs count as one obstacle of the n
        placed = 0
        for k in range(8 * max(n, 1)):
            if placed == target:
                break
            r = _uniform(rng, r_low, r_high)
            if k == 0 and obstruct:  # centred on the middle of the start-goal segment, at most r/2 off it
                t = _uniform(rng, 0.3, 0.7)
                offset = _uniform(rng, -0.5, 0.5) * r
                ux, uy = (gx - sx) / length, (gy - sy) / length
                cx, cy = sx + t * (gx - sx) + offset * -uy, sy + t * (gy - sy) + offset * ux
                if trap_probability > 0.0 and rng.random() < trap_probability:
                    m = _place_trap(rng, obstacles, cx, cy, ux, uy, r, sx, sy, gx, gy, free_radius)
                    if m == 0:
                        break  # a disc of the trap covers start or goal: redraw them
                    placed, target = m, n + m - 1
                    continue
            elif placed and rng.random() < cluster_probability:  # touching or overlapping an earlier one
                anchor = rng.integers(0, placed)  # NumPy's integers(placed)
                angle, overlap = _uniform(rng, -math.pi, math.pi), _uniform(rng, 0.6, 1.0)
                reach = (obstacles[anchor, 2] + r) * overlap
                cx, cy = obstacles[anchor, 0] + reach * math.cos(angle), obstacles[anchor, 1] + reach * math.sin(angle)
            else:
                u = rng.random(2)
                cx, cy = x0 + span_ax * u[0], y0 + span_ay * u[1]
            if _crowds_ends(cx, cy, r, sx, sy, gx, gy, free_radius):
                if k == 0 and obstruct:
                    break  # the obstructing obstacle cannot be placed: redraw start and goal
                continue
            obstacles[placed, 0], obstacles[placed, 1], obstacles[placed, 2] = cx, cy, r
            placed += 1
        if placed < target:
            continue
        ends[0], ends[1], ends[2], ends[3], ends[4] = sx, sy, theta, gx, gy
        found = obstacles[:placed].copy()
        verdict = connected_verdict(sx, sy, gx, gy, found[:, :2].copy(), found[:, 2] + inflation, x0, y0, x1, y1)
        if verdict == 1:
            return FOUND, attempt + 1, ends, found
        if verdict == -1:
            return UNDECIDED, attempt + 1, ends, found
    return EXHAUSTED, tries, ends, obstacles[:0].copy()
