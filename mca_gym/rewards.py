"""The task's reward terms, one formula for the single env (floats) and the vector env (arrays).

Each term is a weight of ``RewardConfig`` times a fact of the step; the reward is their sum in
the order of :data:`TERMS` (tasks may append their own, as the supervisor task's ``switch``).
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

from mca_gym.config import RewardConfig

TERMS: tuple[str, ...] = ("progress", "time", "collision", "goal", "proximity")
"""Names of the task's reward terms (``info["reward_terms"]``), in summation order."""

Value = TypeVar("Value", float, np.ndarray)


def _when(condition: bool | np.ndarray, weight: float) -> float | np.ndarray:
    """``weight`` where ``condition`` holds, else 0.0 (not -0.0), for a bool or a bool array."""
    return np.where(condition, weight, 0.0) if isinstance(condition, np.ndarray) else (weight if condition else 0.0)


def proximity_factor(clearance: Value, distance: float) -> Value:
    """max(0, 1 - clearance / distance): 0 at ``distance`` [m] or more, 1 at contact, >1 inside."""
    if isinstance(clearance, np.ndarray):
        return np.maximum(0.0, 1.0 - clearance / distance)
    return max(0.0, 1.0 - clearance / distance)


def task_terms(
    weights: RewardConfig,
    previous: Value,
    distance: Value,
    failed: bool | np.ndarray,
    success: bool | np.ndarray,
    clearance: Value,
) -> dict[str, Value]:
    """The terms of one step, per world.

    Args:
        weights: the env's reward weights.
        previous: goal distance before the step [m].
        distance: goal distance after it [m].
        failed: the step touched an obstacle or left the arena.
        success: the step reached the goal.
        clearance: distance from the robot's disc to the nearest obstacle surface after it [m]
            (the ``min_clearance`` metric's per-step quantity; the arena edge does not count).
    """
    time = np.full(np.shape(distance), weights.time) if isinstance(distance, np.ndarray) else weights.time
    return {
        "progress": weights.progress * (previous - distance),
        "time": time,
        "collision": _when(failed, weights.collision),
        "goal": _when(success, weights.goal),
        "proximity": weights.proximity * proximity_factor(clearance, weights.proximity_distance),
    }
