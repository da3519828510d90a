"""Observation: goal, ego state, k nearest obstacles and a lidar, in the robot frame, in [-1, 1].

Layout (defaults k = 5 obstacle slots, n = 32 beams; 58 floats)::

    index          name              meaning                                       scale
    0              goal_distance     robot centre to goal [m]                      / goal_range, clipped to 1
    1, 2           goal_cos, _sin    bearing of the goal in the robot frame        -
    3              v                 current forward speed [m/s]                   / v_max
    4              w                 current angular speed [rad/s]                 / w_max
    5              robot_radius      robot disc radius [m]                         / radius_scale
    6 + 4i .. +3   obstacle_i        x, y of centre in robot frame [m], radius     / position_scale, / radius_scale
                                     [m], present mask (1 or 0); sorted by
                                     surface distance; slots past the last
                                     obstacle within the slot range
                                     (sensor.slot_range: lidar_range unless
                                     obstacle_range is set) are all zero
    6 + 4k + j     lidar_j           range along beam j [m], beam angle            / lidar_range
                                     2 pi j / n counter-clockwise from heading;
                                     hits obstacles and the arena bounds
    6 + 4k + n + i obstacle_gap_i    with sensor.gap_range only: surface gap [m]   / gap_range, clipped to [-1, 1]
                                     from obstacle_i to the nearest other one
                                     within the slot range (negative: overlap;
                                     1 when none); 0 for an empty slot
    .. + m         previous_mode_m   supervisor task only: 1 if controller m ran   -
                                     in the last step (m = 0 attraction, 1 avoid
                                     cw, 2 avoid ccw), all 0 after reset

:class:`ObservationLayout` names these fields and decodes them back to SI units, so a policy
(the MCA expert among them) reads ``layout.decode(obs)["goal"]`` instead of magic indices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from mca_gym import perception
from mca_gym.config import RobotConfig, SensorConfig


@dataclass(frozen=True)
class ObservationLayout:
    """Where each field lives in the observation vector, and how to undo its scaling."""

    sensor: SensorConfig
    robot: RobotConfig
    previous_mode: bool = False
    """Three trailing entries: the one-hot controller of the last step (the supervisor task)."""

    @cached_property
    def size(self) -> int:
        """Observation length."""
        return max(field.stop for field in self.slices.values())

    @cached_property
    def _gap_entries(self) -> int:
        return 0 if self.sensor.gap_range is None else self.sensor.n_obstacles

    @cached_property
    def slices(self) -> dict[str, slice]:
        """Field name -> slice of the flat observation."""
        k, n = self.sensor.n_obstacles, self.sensor.n_beams
        end = 6 + 4 * k + n + self._gap_entries
        return {
            "goal_distance": slice(0, 1),
            "goal_bearing": slice(1, 3),
            "v": slice(3, 4),
            "w": slice(4, 5),
            "robot_radius": slice(5, 6),
            "obstacles": slice(6, 6 + 4 * k),
            "lidar": slice(6 + 4 * k, 6 + 4 * k + n),
            **({"obstacle_gaps": slice(6 + 4 * k + n, end)} if self._gap_entries else {}),
            **({"previous_mode": slice(end, end + 3)} if self.previous_mode else {}),
        }

    @cached_property
    def beam_angles(self) -> np.ndarray:
        """Beam angles in the robot frame [rad] (read-only)."""
        angles = np.arange(self.sensor.n_beams) * (2.0 * math.pi / max(self.sensor.n_beams, 1))
        angles.flags.writeable = False
        return angles

    @cached_property
    def beam_directions(self) -> np.ndarray:
        """(n, 2) unit vectors of the beams in the robot frame (read-only)."""
        directions = np.stack([np.cos(self.beam_angles), np.sin(self.beam_angles)], axis=-1)
        directions.flags.writeable = False
        return directions

    def _checked(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` as float64, refused unless its last axis is the layout's size."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.shape[-1] != self.size:
            raise ValueError(f"observation has {obs.shape[-1]} entries, the layout expects {self.size}")
        return obs

    def speeds(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """``v`` [m/s] and ``w`` [rad/s] of one observation (D,) or a batch (B, D), as :meth:`decode` gives them."""
        return self._speeds(self._checked(obs))

    def _speeds(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {"v": obs[..., 3] * self.robot.v_max, "w": obs[..., 4] * self.robot.w_max}

    def decode(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Fields in SI units, for one observation (D,) or a batch (B, D).

        Returns:
            ``goal`` (..., 2) goal position in the robot frame [m] (distance saturates at
            goal_range, the bearing is exact); ``goal_distance`` (...) [m]; ``v`` [m/s];
            ``w`` [rad/s]; ``robot_radius`` [m]; ``obstacles`` (..., k, 3) centre x, y [m] and
            radius [m] in the robot frame; ``obstacle_mask`` (..., k) bool; ``lidar`` (..., n) [m];
            with ``gap_range``, ``obstacle_gaps`` (..., k) [m] (clipped to +-gap_range); with
            ``previous_mode``, ``previous_mode`` (...) int, -1 after a reset.
        """
        obs = self._checked(obs)
        s, sc = self.slices, self.sensor
        distance = obs[..., 0] * sc.goal_range
        bearing = obs[..., s["goal_bearing"]]
        slots = obs[..., s["obstacles"]].reshape(*obs.shape[:-1], sc.n_obstacles, 4)
        obstacles = np.concatenate([slots[..., :2] * sc.position_scale, slots[..., 2:3] * sc.radius_scale], axis=-1)
        fields = {
            "goal": bearing * distance[..., None],
            "goal_distance": distance,
            **self._speeds(obs),
            "robot_radius": obs[..., 5] * sc.radius_scale,
            "obstacles": obstacles,
            "obstacle_mask": slots[..., 3] > 0.5,
            "lidar": obs[..., s["lidar"]] * sc.lidar_range,
        }
        if self._gap_entries:
            fields["obstacle_gaps"] = obs[..., s["obstacle_gaps"]] * sc.gap_range
        if self.previous_mode:
            one_hot = obs[..., s["previous_mode"]]
            fields["previous_mode"] = np.where(one_hot.max(axis=-1) > 0.5, one_hot.argmax(axis=-1), -1)
        return fields


def _kernel_inputs(
    sensor: SensorConfig, robot: RobotConfig, previous_mode: bool
) -> tuple[ObservationLayout, SensorConfig, np.ndarray, np.ndarray]:
    """(layout, sensor config, (2, n) beam unit vectors in the robot frame, the kernel's constants)."""
    layout = ObservationLayout(sensor, robot, previous_mode)
    return layout, sensor, np.ascontiguousarray(layout.beam_directions.T), perception.scales(sensor, robot)


class Sensors:
    """Builds observations from the robot state and the (static) scene geometry.

    Call :meth:`set_scene` once per episode, then :meth:`observe` every step. Everything is
    exact geometry (ray-circle and ray-box intersections, no ray marching), computed by
    :func:`mca_gym.perception.observe_world`, which runs :class:`BatchSensors`'s kernel
    (:func:`mca_gym.perception.observe_worlds`) on a batch of one world.
    """

    def __init__(self, sensor: SensorConfig, robot: RobotConfig, previous_mode: bool = False) -> None:
        """``previous_mode``: leave the layout's three previous-controller entries (zero) for the env."""
        self.layout, self.cfg, self._beams, self._constants = _kernel_inputs(sensor, robot, previous_mode)
        self._state = np.zeros((1, 7))  # the kernel's scratch
        self.set_scene(np.zeros((0, 3)), (0.0, 0.0), (0.0, 0.0, 1.0, 1.0), 0.0)

    def set_scene(
        self, obstacles: np.ndarray, goal: tuple[float, float], bounds: tuple[float, ...], robot_radius: float
    ) -> None:
        """Cache the episode's geometry: obstacles (N, 3) [m], goal [m], bounds [m], robot radius [m]."""
        # the radii were checked against radius_scale (validation.representable); (1, ...) arrays: a batch of one
        obstacles = np.asarray(obstacles, dtype=float)
        self._centres = np.ascontiguousarray(obstacles[None, :, :2])
        self._radii = np.ascontiguousarray(obstacles[None, :, 2])
        self._valid = np.ones((1, len(obstacles)), dtype=bool)
        self._goal = np.array([goal], dtype=float)
        self._bounds = np.array([bounds], dtype=float)
        self._robot_radius = np.array([robot_radius], dtype=float)

    @property
    def scene(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The cached geometry, one world: centres (1, M, 2), radii (1, M), valid (1, M), robot radius (1,) [m]."""
        return self._centres, self._radii, self._valid, self._robot_radius

    def observe(self, x: float, y: float, theta: float, v: float, w: float) -> tuple[np.ndarray, float, float]:
        """Observation (float32, in [-1, 1]), distance [m] to the nearest obstacle surface, goal distance [m]."""
        out = np.empty(self.layout.size, dtype=np.float32)
        nearest, goal_distance = perception.observe_world(
            out, x, y, theta, v, w, self._goal, self._bounds, self._robot_radius, self._centres, self._radii,
            self._valid, self._beams, self._constants, self.cfg.n_obstacles, self._state,
        )  # fmt: skip
        return out, nearest, goal_distance


class BatchSensors:
    """``Sensors.observe`` for N worlds, written in place: goal, ego, k nearest obstacles and lidar."""

    def __init__(self, sensor: SensorConfig, robot: RobotConfig, previous_mode: bool = False) -> None:
        self.layout, self.cfg, self._beams, self._constants = _kernel_inputs(sensor, robot, previous_mode)

    def observe(
        self,
        obs: np.ndarray,
        nearest: np.ndarray,
        goal_distance: np.ndarray,
        mask: np.ndarray,
        pose: np.ndarray,
        v: np.ndarray,
        w: np.ndarray,
        goal: np.ndarray,
        bounds: np.ndarray,
        robot_radius: np.ndarray,
        centres: np.ndarray,
        radii: np.ndarray,
        valid: np.ndarray,
    ) -> None:
        """Observe the worlds of ``mask`` (N,): their rows of obs (N, D) float32, nearest and goal_distance (N,) [m].

        The other rows are left alone. pose (N, 3); v, w (N,); goal (N, 2); bounds (N, 4);
        robot_radius (N,); centres (N, M, 2), radii (N, M), valid (N, M), all float64 but valid.
        """
        perception.observe_worlds(
            obs, nearest, goal_distance, np.flatnonzero(mask), pose, v, w, goal, bounds, robot_radius,
            centres, radii, valid, self._beams, self._constants, self.cfg.n_obstacles,
        )  # fmt: skip
