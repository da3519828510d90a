"""The continuous action: ``Box(-1, 1, (2,))`` mapped linearly to (v, w).

``a[0] = -1 .. 1`` maps to ``v = 0 .. v_max`` (the unicycle does not reverse) and
``a[1] = -1 .. 1`` to ``w = -w_max .. w_max``. Out-of-range values are clipped; NaN, inf or a
wrong shape raise ``ValueError``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mca_gym import validation as check
from mca_gym.config import RobotConfig


def to_command(action: Any, robot: RobotConfig) -> tuple[float, float]:
    """Validated, clipped action -> (v [m/s], w [rad/s]).

    Raises:
        ValueError: the action is not 2 finite numbers; the message shows the action.
    """
    arr = check.action_array(action, (2,), "(v, w)")
    a0, a1 = float(arr[0]), float(arr[1])
    a0 = min(max(a0, -1.0), 1.0)
    a1 = min(max(a1, -1.0), 1.0)
    return 0.5 * (a0 + 1.0) * robot.v_max, a1 * robot.w_max


def to_commands(actions: Any, robot: RobotConfig, num_envs: int) -> tuple[np.ndarray, np.ndarray]:
    """Validated, clipped actions (N, 2) -> (v [m/s], w [rad/s]) arrays; :func:`to_command` for N rows.

    Raises:
        ValueError: not an (N, 2) array of finite numbers; the message names the rows with NaN or inf.
    """
    a = np.clip(check.action_array(actions, (num_envs, 2), "(num_envs, (v, w))"), -1.0, 1.0)
    return 0.5 * (a[:, 0] + 1.0) * robot.v_max, a[:, 1] * robot.w_max


def from_command(v: Any, w: Any, robot: RobotConfig) -> np.ndarray:
    """(v [m/s], w [rad/s]), scalars or arrays -> action(s) in [-1, 1], float32, last axis (v, w)."""
    a0 = np.minimum(np.maximum(2.0 * np.asarray(v, dtype=np.float64) / robot.v_max - 1.0, -1.0), 1.0)
    a1 = np.minimum(np.maximum(np.asarray(w, dtype=np.float64) / robot.w_max, -1.0), 1.0)
    out = np.empty(a0.shape + (2,), dtype=np.float32)
    out[..., 0], out[..., 1] = a0, a1
    return out
