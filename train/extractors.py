"""Feature extractors for SB3 policies on the project's observation (``mca_gym.ObservationLayout``).

:class:`ObstacleSetExtractor` encodes the k obstacle slots as a set (Zaheer et al., "Deep Sets",
NeurIPS 2017): one small network applied to every slot, then masked sum and max pooling, so the
features do not depend on which slot an obstacle lands in. The slots are sorted by surface
distance, so under a flat MLP two obstacles that swap rank swap inputs, a jump in the input for a
continuous change of the geometry. The other fields (goal, speeds, robot radius, lidar and, on the
supervisor ids, the previous mode) pass through unchanged.

The slot values must reach the extractor on one common scale (the env's own, in [-1, 1]): a
per-entry normalisation such as VecNormalize scales each slot differently and undoes the invariance.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from mca_gym.config import RobotConfig, SensorConfig
from mca_gym.sensors import ObservationLayout

SLOT_FEATURES = 4
"""Entries per obstacle slot: x, y, r, mask, as ``ObservationLayout.decode`` reads them."""


class ObstacleSetExtractor(BaseFeaturesExtractor):
    """Order-invariant features of the obstacle slots, beside the observation's other fields.

    Args:
        observation_space: the env's flat ``Box`` observation.
        n_obstacles: the env's k obstacle slots (``SensorConfig.n_obstacles``).
        hidden: width of the per-slot network's two tanh layers; the features are the other
            fields plus ``2 * hidden`` pooled values (masked sum, masked max).

    Raises:
        ValueError: the observation is not a flat Box long enough for ``n_obstacles`` slots, or a
            size is not positive.
    """

    def __init__(self, observation_space: gym.spaces.Box, n_obstacles: int = 5, hidden: int = 64) -> None:
        if not isinstance(observation_space, gym.spaces.Box) or len(observation_space.shape) != 1:
            raise ValueError(f"ObstacleSetExtractor needs a flat Box observation, got {observation_space}")
        if n_obstacles < 1 or hidden < 1:
            raise ValueError(f"n_obstacles and hidden must be >= 1, got {n_obstacles} and {hidden}")
        size = observation_space.shape[0]
        slots = ObservationLayout(SensorConfig(n_obstacles=n_obstacles), RobotConfig()).slices["obstacles"]
        self._start, self._end = slots.start, slots.stop  # where the layout puts k slots, whatever the rest
        if size < self._end:
            raise ValueError(
                f"an observation of {size} entries has no room for {n_obstacles} obstacle slots "
                f"(entries {self._start}-{self._end - 1}); pass the env's SensorConfig.n_obstacles"
            )
        super().__init__(observation_space, features_dim=size - SLOT_FEATURES * n_obstacles + 2 * hidden)
        self.n_obstacles = n_obstacles
        self.slot_net = nn.Sequential(nn.Linear(SLOT_FEATURES, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """(B, D) observations -> (B, features_dim): other fields, then masked sum and max of the slots."""
        slots = observations[:, self._start : self._end].reshape(-1, self.n_obstacles, SLOT_FEATURES)
        present = slots[..., 3:4] > 0.5  # (B, k, 1); zero-padded slots have mask 0
        encoded = self.slot_net(slots)
        summed = torch.where(present, encoded, 0.0).sum(dim=1)
        largest = torch.where(present, encoded, -1.0).amax(dim=1)  # tanh's floor when no slot is filled
        return torch.cat([observations[:, : self._start], observations[:, self._end :], summed, largest], dim=1)


EXTRACTORS: dict[str, type[BaseFeaturesExtractor]] = {"ObstacleSetExtractor": ObstacleSetExtractor}
"""Feature extractors a recipe may name in ``policy_kwargs.features_extractor_class``."""
