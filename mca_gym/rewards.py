"""The task's reward terms: one compiled formula, called per step by the single env and per world by the vector env.

Each term is a weight of ``RewardConfig`` times a fact of the step; the reward is their sum in
the order of :data:`TERMS` (tasks may append their own, as the supervisor task's ``switch``).
:func:`step_terms` is the formula; :func:`task_terms` names its values for the single env's info,
and :func:`mca_gym.batch.settle` calls it row by row.
"""

from __future__ import annotations

from numba import njit

from mca_gym.config import RewardConfig

TERMS: tuple[str, ...] = ("progress", "time", "collision", "goal", "proximity")
"""Names of the task's reward terms (``info["reward_terms"]``), in summation order."""


@njit(cache=True)
def proximity_factor(clearance: float, distance: float) -> float:
    """max(0, 1 - clearance / distance): 0 at ``distance`` [m] or more, 1 at contact, >1 inside."""
    return max(0.0, 1.0 - clearance / distance)


@njit(cache=True)
def step_terms(
    progress: float,
    time: float,
    collision: float,
    goal: float,
    proximity: float,
    proximity_distance: float,
    previous: float,
    distance: float,
    failed: bool,
    success: bool,
    clearance: float,
) -> tuple[float, float, float, float, float]:
    """The terms of one step, in the order of :data:`TERMS`.

    The first six arguments are :func:`weights_of` the env's ``RewardConfig``.

    Args:
        progress: weight per metre of goal distance gained.
        time: reward of every step.
        collision: reward of a step that touches an obstacle or leaves the arena.
        goal: reward of the step that reaches the goal.
        proximity: weight of the proximity factor.
        proximity_distance: clearance [m] at which the proximity factor reaches 0.
        previous: goal distance before the step [m].
        distance: goal distance after it [m].
        failed: the step touched an obstacle or left the arena.
        success: the step reached the goal.
        clearance: distance from the robot's disc to the nearest obstacle surface after it [m]
            (the ``min_clearance`` metric's per-step quantity; the arena edge does not count).
    """
    return (
        progress * (previous - distance),
        time,
        collision if failed else 0.0,
        goal if success else 0.0,
        proximity * proximity_factor(clearance, proximity_distance),
    )


def weights_of(weights: RewardConfig) -> tuple[float, float, float, float, float, float]:
    """The first six arguments of :func:`step_terms`: progress, time, collision, goal, proximity, proximity distance."""
    return (
        float(weights.progress),
        float(weights.time),
        float(weights.collision),
        float(weights.goal),
        float(weights.proximity),
        float(weights.proximity_distance),
    )


def task_terms(
    weights: tuple[float, ...], previous: float, distance: float, failed: bool, success: bool, clearance: float
) -> dict[str, float]:
    """:func:`step_terms` by name (the single env's ``info["reward_terms"]``); ``weights``: :func:`weights_of`."""
    progress, time, collision, goal, proximity = step_terms(*weights, previous, distance, failed, success, clearance)
    return {"progress": progress, "time": time, "collision": collision, "goal": goal, "proximity": proximity}
