"""Policy input features: the observation plus each obstacle's position relative to the goal line.

The MCA supervisor decides with the goal line: an obstacle obstructs when the segment robot ->
goal enters its limit-cycle disc, and an avoidance ends at the tangent point where the goal
direction clears every disc of the cluster (``mca_gym.controllers.supervisor``, rules 2 and 6).
Those tests are products of the goal bearing and the obstacle offsets, which an MLP fed the raw
robot-frame observation has to approximate from the few demonstrations at mode boundaries (about
1 pair in 80). ``GoalFrameFeatures`` hands them over: for each obstacle slot, its centre rotated
into the frame whose x axis points at the goal, the clearance of the goal line from the disc of
radius r + robot radius, and how far beyond the goal the centre lies. The raw observation is
kept, so nothing is lost; no expert state enters.

It decodes the env's scaling, so it needs the raw observation: use it with ``normalize: false``.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from mca_gym.sensors import ObservationLayout

FEATURES_PER_SLOT = 4


class GoalFrameFeatures(BaseFeaturesExtractor):
    """Raw observation followed by 4 features per obstacle slot, each divided by position_scale.

    For slot i with centre (x, y) [m] in the robot frame, radius r [m], goal bearing (c, s) and
    goal distance D [m], robot radius R [m]:

    ============  ==============================  ===========================================
    feature       formula                         meaning
    ============  ==============================  ===========================================
    along         x c + y s                       distance of the centre along the goal line
    across        -x s + y c                      signed offset from it (left positive)
    clearance     abs(across) - (r + R)           > 0: the goal line passes the disc
    past_goal     along - D                       > 0: the centre lies beyond the goal
    ============  ==============================  ===========================================

    Empty slots give zeros. ``D`` saturates at the sensor's goal range, as in the observation.
    """

    needs_raw_observation = True
    """It undoes the env's scaling itself; ``baselines.ppo.load_ppo`` refuses normalisation statistics."""

    def __init__(self, observation_space: gym.spaces.Box, layout: ObservationLayout) -> None:
        if observation_space.shape != (layout.size,):
            raise ValueError(
                f"GoalFrameFeatures was given the layout of a {layout.size}-entry observation, "
                f"but the observation space has shape {observation_space.shape}"
            )
        k = layout.sensor.n_obstacles
        super().__init__(observation_space, features_dim=layout.size + FEATURES_PER_SLOT * k)
        slices = layout.slices
        self.slots, self.k = slices["obstacles"], k
        self.bearing, self.distance = slices["goal_bearing"], slices["goal_distance"]
        self.own_radius = slices["robot_radius"]
        self.position_scale = layout.sensor.position_scale
        self.radius_scale = layout.sensor.radius_scale
        self.goal_range = layout.sensor.goal_range

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        slots = observations[:, self.slots].reshape(-1, self.k, 4)
        x, y = slots[..., 0] * self.position_scale, slots[..., 1] * self.position_scale
        radius, present = slots[..., 2] * self.radius_scale, slots[..., 3]
        bearing = observations[:, self.bearing]
        c, s = bearing[:, 0:1], bearing[:, 1:2]
        goal_distance = observations[:, self.distance] * self.goal_range
        robot_radius = observations[:, self.own_radius] * self.radius_scale
        along = x * c + y * s
        across = y * c - x * s
        clearance = across.abs() - (radius + robot_radius)
        past_goal = along - goal_distance
        features = torch.stack([along, across, clearance, past_goal], dim=-1) * present[..., None]
        return torch.cat([observations, features.flatten(1) / self.position_scale], dim=1)


EXTRACTORS = {"GoalFrameFeatures": GoalFrameFeatures}
"""Feature extractors a hyperparameter file may name in ``policy_kwargs.features_extractor_class``."""
