"""The vector env's infos: Gymnasium's dict of (N,) arrays, each key with its ``_key`` mask.

Pure functions of the per-world tracker (:class:`mca_gym.metrics.BatchTracker`) and the rows they
concern: :func:`step_info` every step, :func:`end_info` on the steps where episodes end, and
:func:`merge` to overwrite the rows of worlds that started a new episode.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from mca_gym.metrics import BatchTracker


def step_info(
    tracker: BatchTracker, distance: np.ndarray, terms: dict[str, np.ndarray], mask: np.ndarray
) -> dict[str, Any]:
    """The single env's info keys, marked for the worlds of ``mask``.

    Outcome flags, goal distance [m], path length [m], clearance [m] and the reward terms
    (``terms``: fresh (N,) arrays, 0 outside ``mask``; the info keeps them).
    """
    t = tracker
    values = {
        "is_success": t.success.copy(),
        "collision": t.collision.copy(),
        "out_of_bounds": t.out_of_bounds.copy(),
        "distance_to_goal": distance.copy(),
        "path_length": t.path_length.copy(),
        "min_clearance": t.min_clearance.copy(),
    }
    info: dict[str, Any] = {}
    for key, value in values.items():
        info[key], info[f"_{key}"] = value, mask.copy()
    info["reward_terms"] = dict(terms)
    info["reward_terms"].update({f"_{k}": mask.copy() for k in terms})
    info["_reward_terms"] = mask.copy()
    return info


def end_info(
    tracker: BatchTracker,
    returns: np.ndarray,
    started_at: np.ndarray,
    ended: np.ndarray,
    timeout: np.ndarray,
    dt: float,
) -> dict[str, Any]:
    """``episode`` and ``episode_metrics`` of the worlds of ``ended``.

    ``episode``: return, length and wall seconds since ``started_at``, as
    ``RecordEpisodeStatistics``; ``episode_metrics``: the DESIGN section 6 counts that need no
    reference path. ``timeout`` marks the episodes cut by the time limit; ``dt`` is the step [s].
    """
    t = tracker
    now = time.perf_counter()
    episode = {
        "r": np.where(ended, returns, 0.0),
        "l": np.where(ended, t.steps, 0),
        "t": np.where(ended, np.round(now - started_at, 6), 0.0),
        **{f"_{k}": ended.copy() for k in "rlt"},
    }
    metrics = {
        "success": t.success & ended,
        "collision": t.collision & ended,
        "out_of_bounds": t.out_of_bounds & ended,
        "timeout": timeout & ended,
        "steps": np.where(ended, t.steps, 0),
        "path_length": np.where(ended, t.path_length, 0.0),
        "steering_reversals": np.where(ended, t.steering_reversals, 0),
        "min_clearance": np.where(ended, t.min_clearance, np.inf),
        "time_to_goal": np.where(ended & t.success, t.steps * dt, np.nan),
    }
    return {
        "episode": episode,
        "_episode": ended.copy(),
        "episode_metrics": {**metrics, **{f"_{k}": ended.copy() for k in metrics}},
        "_episode_metrics": ended.copy(),
    }


def merge(infos: dict[str, Any], key: str, value: Any, mask: np.ndarray) -> None:
    """Overwrite the rows of ``mask`` of info entry ``key`` (arrays and nested dicts of arrays)."""
    if key.startswith("_"):
        infos[key] = infos.get(key, np.zeros_like(value)) | value
    elif isinstance(value, dict):
        inner = infos.setdefault(key, {})
        for k, v in value.items():
            merge(inner, k, v, mask)
    elif key in infos:
        infos[key] = np.where(mask.reshape(-1, *([1] * (np.ndim(value) - 1))), value, infos[key])
    else:
        infos[key] = value
