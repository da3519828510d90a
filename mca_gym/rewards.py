"""The task's reward terms: one compiled formula, called per step by the single env and per world by the vector env.

Each term is a weight of ``RewardConfig`` times a fact of the step; the reward is their sum in
the order of :data:`TERMS` (tasks may append their own, as the supervisor task's ``switch``).
:func:`step_terms` is the formula; :func:`task_terms` names its values for the single env's info,
and :func:`mca_gym.batch.settle` calls it row by row.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mca_gym.config import RewardConfig

TERMS: tuple[str, ...] = ("progress", "time", "collision", "goal", "proximity", "narrow_gap")
"""Names of the task's reward terms (``info["reward_terms"]``), in summation order."""


@njit(cache=True)
def proximity_factor(clearance: float, distance: float) -> float:
    """max(0, 1 - clearance / distance): 0 at ``distance`` [m] or more, 1 at contact, >1 inside."""
    return max(0.0, 1.0 - clearance / distance)


@njit(cache=True)
def narrow_gap_factor(
    x: float,
    y: float,
    centres: np.ndarray,
    radii: np.ndarray,
    valid: np.ndarray,
    robot_radius: float,
    width: float,
    distance: float,
) -> float:
    """How far the robot's centre (x, y) [m] is into the nearest of the map's narrow gaps, in [0, 1].

    A pair of obstacles a, b (centres (M, 2), radii (M,) [m], the rows of ``valid``) makes a narrow
    gap when its surfaces are less than 2 ``robot_radius`` + ``width`` [m] apart, touching and
    overlapping pairs included. The detour |p - c_a| + |p - c_b| - |c_a - c_b| [m] of the robot's
    centre p is 0 on the segment between the two centres (in the gap) and grows on every side; the
    factor is the largest over the narrow pairs of max(0, 1 - detour / ``distance``), so 0 at a
    detour of ``distance`` or more and with no narrow pair.
    """
    best = 0.0
    limit = 2.0 * robot_radius + width
    for a in range(len(radii)):
        if not valid[a]:
            continue
        ax, ay = centres[a, 0], centres[a, 1]
        to_a = math.hypot(x - ax, y - ay)
        for b in range(a + 1, len(radii)):
            if not valid[b]:
                continue
            bx, by = centres[b, 0], centres[b, 1]
            span = math.hypot(bx - ax, by - ay)
            if span - radii[a] - radii[b] >= limit:
                continue
            best = max(best, 1.0 - (to_a + math.hypot(x - bx, y - by) - span) / distance)
    return best


@njit(cache=True)
def narrow_gap_factors(
    out: np.ndarray,
    mask: np.ndarray,
    pose: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    valid: np.ndarray,
    robot_radius: np.ndarray,
    width: float,
    distance: float,
) -> None:
    """:func:`narrow_gap_factor` of the worlds of ``mask`` into ``out`` (N,); pose (N, 3), centres (N, M, 2) [m]."""
    for n in range(len(mask)):
        if mask[n]:
            out[n] = narrow_gap_factor(
                pose[n, 0], pose[n, 1], centres[n], radii[n], valid[n], robot_radius[n], width, distance
            )


@njit(cache=True)
def step_terms(
    progress: float,
    time: float,
    collision: float,
    goal: float,
    proximity: float,
    proximity_distance: float,
    narrow_gap: float,
    previous: float,
    distance: float,
    failed: bool,
    success: bool,
    clearance: float,
    narrow: float,
) -> tuple[float, float, float, float, float, float]:
    """The terms of one step, in the order of :data:`TERMS`.

    The first seven arguments are :func:`weights_of` the env's ``RewardConfig``.

    Args:
        progress: weight per metre of goal distance gained.
        time: reward of every step.
        collision: reward of a step that touches an obstacle or leaves the arena.
        goal: reward of the step that reaches the goal.
        proximity: weight of the proximity factor.
        proximity_distance: clearance [m] at which the proximity factor reaches 0.
        narrow_gap: weight of the narrow-gap factor.
        previous: goal distance before the step [m].
        distance: goal distance after it [m].
        failed: the step touched an obstacle or left the arena.
        success: the step reached the goal.
        clearance: distance from the robot's disc to the nearest obstacle surface after it [m]
            (the ``min_clearance`` metric's per-step quantity; the arena edge does not count).
        narrow: :func:`narrow_gap_factor` after the step (0 where the weight is 0: not computed).
    """
    return (
        progress * (previous - distance),
        time,
        collision if failed else 0.0,
        goal if success else 0.0,
        proximity * proximity_factor(clearance, proximity_distance),
        narrow_gap * narrow,
    )


def weights_of(weights: RewardConfig) -> tuple[float, float, float, float, float, float, float]:
    """The first seven arguments of :func:`step_terms` (its weights and the proximity distance), in its order."""
    return (
        float(weights.progress),
        float(weights.time),
        float(weights.collision),
        float(weights.goal),
        float(weights.proximity),
        float(weights.proximity_distance),
        float(weights.narrow_gap),
    )


def task_terms(
    weights: tuple[float, ...],
    previous: float,
    distance: float,
    failed: bool,
    success: bool,
    clearance: float,
    narrow: float,
) -> dict[str, float]:
    """:func:`step_terms` by name (the single env's ``info["reward_terms"]``); ``weights``: :func:`weights_of`."""
    values = step_terms(*weights, previous, distance, failed, success, clearance, narrow)
    return dict(zip(TERMS, values, strict=True))
