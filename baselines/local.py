"""What the reactive classics (``dwa``, ``apf``) perceive, and the episode bookkeeping they share.

Both act on the observation only, batched over envs, in the robot frame (x ahead, y left):

* the decoded obstacle slots are circles (centre, radius) with their exact surfaces;
* lidar returns that no slot circle explains (the arena walls, obstacles beyond the k nearest)
  are points (radius 0). A return is explained when it lies within ``EXPLAINED`` of a slot
  circle's surface (the float32 observation resolves ~1e-6 m).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mca_gym.actions import from_command
from mca_gym.policies import env_facts, policy_inputs
from mca_gym.sensors import ObservationLayout

EXPLAINED = 1e-3
"""Distance [m] from a slot circle's surface within which a lidar return is that circle's."""


def sensed_obstacles(
    decoded: dict[str, np.ndarray], layout: ObservationLayout, within: np.ndarray | None = None
) -> tuple[np.ndarray, ...]:
    """(centres (N, M, 2) [m], radii (N, M) [m], valid (N, M)) in the robot frame: slot circles, then lidar points.

    Present obstacles come first in each row; M is the largest count in the batch (at least 1).
    ``within``: (N,) distance [m] from the robot centre beyond which an obstacle's surface is
    dropped (one that no motion considered can reach).

    ``decoded``: ``layout.decode`` of a batch (N, D).
    """
    circles = decoded["obstacles"]  # (N, k, 3)
    mask = decoded["obstacle_mask"]  # (N, k)
    ranges = decoded["lidar"]  # (N, B)
    points = ranges[..., None] * layout.beam_directions  # (N, B, 2)
    dx = points[:, :, None, 0] - circles[:, None, :, 0]
    dy = points[:, :, None, 1] - circles[:, None, :, 1]
    gap = np.sqrt(dx * dx + dy * dy) - circles[:, None, :, 2]
    explained = (np.abs(gap) < EXPLAINED) & mask[:, None, :]
    returns = (ranges < layout.sensor.lidar_range * (1.0 - 1e-6)) & ~explained.any(axis=2)
    centres = np.concatenate([circles[..., :2], points], axis=1)
    radii = np.concatenate([circles[..., 2], np.zeros(ranges.shape)], axis=1)
    valid = np.concatenate([mask, returns], axis=1)
    if within is not None:
        valid &= np.hypot(centres[..., 0], centres[..., 1]) - radii <= within[:, None]
    return pack(centres, radii, valid)


def pack(centres: np.ndarray, radii: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same obstacles, present ones first in each row, in as many columns as the fullest row needs (>= 1)."""
    if len(valid) == 1:  # one env: its present columns in order (what the stable sort below gives), cheaper
        present = np.flatnonzero(valid[0])
        if not len(present):
            present = np.zeros(1, dtype=np.intp)
        return centres[:, present], radii[:, present], valid[:, present]
    order = np.argsort(~valid, axis=1, kind="stable")[:, : max(int(valid.sum(axis=1).max(initial=0)), 1)]
    rows = np.arange(len(valid))[:, None]
    return centres[rows, order], radii[rows, order], valid[rows, order]


class LocalPlanner:
    """Common face of the reactive classics: built from an env, ``predict`` on (D,) or (N, D) observations.

    Subclasses implement :meth:`commands` on decoded batches and may keep per-env memory in a
    state; ``episode_start`` follows SB3 (True where an episode begins, and at the first call).
    """

    def __init__(self, env: Any) -> None:
        config, layout, self.next_step_autoreset = env_facts(env)
        if layout.previous_mode:
            raise ValueError("the reactive classics drive (v, w): run them on the flat ids, not the supervisor task")
        self.env_config, self.layout = config, layout
        self.robot, self.dt = config.robot, config.dt

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """Actions in [-1, 1] for one observation (D,) or a batch (N, D); SB3's contract."""
        obs, batched, starts = policy_inputs(self.layout, observation, episode_start)
        decoded = self.layout.decode(obs)
        v, w, state = self.commands(decoded, state, starts)
        actions = from_command(v, w, self.robot)
        return (actions if batched else actions[0]), state

    def commands(
        self, decoded: dict[str, np.ndarray], state: Any, starts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, Any]:
        """(v [m/s], w [rad/s], state) for a decoded batch."""
        raise NotImplementedError
