"""The continuous action: ``Box(-1, 1, (2,))`` mapped linearly to (v, w).

``a[0] = -1 .. 1`` maps to ``v = 0 .. v_max`` (the unicycle does not reverse) and
``a[1] = -1 .. 1`` to ``w = -w_max .. w_max``. Out-of-range values are clipped; NaN, inf or a
wrong shape raise ``ValueError``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mca_gym.config import RobotConfig


def to_command(action: Any, robot: RobotConfig) -> tuple[float, float]:
    """Validated, clipped action -> (v [m/s], w [rad/s]).

    Raises:
        ValueError: the action is not 2 finite numbers; the message shows the action.
    """
    try:
        arr = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action must be 2 numbers in [-1, 1] (v, w), got {action!r}") from None
    if arr.shape != (2,):
        raise ValueError(f"action must have shape (2,) = (v, w), got shape {arr.shape}: {action!r}")
    a0, a1 = float(arr[0]), float(arr[1])
    if not (math.isfinite(a0) and math.isfinite(a1)):
        raise ValueError(f"action must be finite, got {action!r} (NaN or inf from the policy?)")
    a0 = min(max(a0, -1.0), 1.0)
    a1 = min(max(a1, -1.0), 1.0)
    return 0.5 * (a0 + 1.0) * robot.v_max, a1 * robot.w_max


def to_commands(actions: np.ndarray, robot: RobotConfig) -> tuple[np.ndarray, np.ndarray]:
    """Finite actions (N, 2), already checked -> clipped (v [m/s], w [rad/s]) arrays; :func:`to_command` for N rows."""
    a = np.clip(actions, -1.0, 1.0)
    return 0.5 * (a[:, 0] + 1.0) * robot.v_max, a[:, 1] * robot.w_max


def from_command(v: Any, w: Any, robot: RobotConfig) -> np.ndarray:
    """(v [m/s], w [rad/s]), scalars or arrays -> action(s) in [-1, 1], float32, last axis (v, w)."""
    a0 = np.clip(2.0 * np.asarray(v, dtype=np.float64) / robot.v_max - 1.0, -1.0, 1.0)
    a1 = np.clip(np.asarray(w, dtype=np.float64) / robot.w_max, -1.0, 1.0)
    return np.stack([a0, a1], axis=-1).astype(np.float32)
