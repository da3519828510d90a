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
                                     surface distance, slots beyond lidar range
                                     or past the last obstacle are all zero
    6 + 4k + j     lidar_j           range along beam j [m], beam angle            / lidar_range
                                     2 pi j / n counter-clockwise from heading;
                                     hits obstacles and the arena bounds
    6 + 4k + n + m previous_mode_m   supervisor task only: 1 if controller m ran   -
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
        return 6 + 4 * self.sensor.n_obstacles + self.sensor.n_beams + (3 if self.previous_mode else 0)

    @cached_property
    def slices(self) -> dict[str, slice]:
        """Field name -> slice of the flat observation."""
        k, n = self.sensor.n_obstacles, self.sensor.n_beams
        return {
            "goal_distance": slice(0, 1),
            "goal_bearing": slice(1, 3),
            "v": slice(3, 4),
            "w": slice(4, 5),
            "robot_radius": slice(5, 6),
            "obstacles": slice(6, 6 + 4 * k),
            "lidar": slice(6 + 4 * k, 6 + 4 * k + n),
            **({"previous_mode": slice(6 + 4 * k + n, 6 + 4 * k + n + 3)} if self.previous_mode else {}),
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

    def decode(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Fields in SI units, for one observation (D,) or a batch (B, D).

        Returns:
            ``goal`` (..., 2) goal position in the robot frame [m] (distance saturates at
            goal_range, the bearing is exact); ``goal_distance`` (...) [m]; ``v`` [m/s];
            ``w`` [rad/s]; ``robot_radius`` [m]; ``obstacles`` (..., k, 3) centre x, y [m] and
            radius [m] in the robot frame; ``obstacle_mask`` (..., k) bool; ``lidar`` (..., n) [m];
            with ``previous_mode``, ``previous_mode`` (...) int, -1 after a reset.
        """
        obs = np.asarray(obs, dtype=np.float64)
        if obs.shape[-1] != self.size:
            raise ValueError(f"observation has {obs.shape[-1]} entries, the layout expects {self.size}")
        s, sc = self.slices, self.sensor
        distance = obs[..., 0] * sc.goal_range
        bearing = obs[..., s["goal_bearing"]]
        slots = obs[..., s["obstacles"]].reshape(*obs.shape[:-1], sc.n_obstacles, 4)
        obstacles = np.concatenate([slots[..., :2] * sc.position_scale, slots[..., 2:3] * sc.radius_scale], axis=-1)
        fields = {
            "goal": bearing * distance[..., None],
            "goal_distance": distance,
            "v": obs[..., 3] * self.robot.v_max,
            "w": obs[..., 4] * self.robot.w_max,
            "robot_radius": obs[..., 5] * sc.radius_scale,
            "obstacles": obstacles,
            "obstacle_mask": slots[..., 3] > 0.5,
            "lidar": obs[..., s["lidar"]] * sc.lidar_range,
        }
        if self.previous_mode:
            one_hot = obs[..., s["previous_mode"]]
            fields["previous_mode"] = np.where(one_hot.max(axis=-1) > 0.5, one_hot.argmax(axis=-1), -1)
        return fields


class Sensors:
    """Builds observations from the robot state and the (static) scene geometry.

    Call :meth:`set_scene` once per episode, then :meth:`observe` every step. Everything is
    exact geometry: ray-circle and ray-box intersections, no ray marching.
    """

    def __init__(self, sensor: SensorConfig, robot: RobotConfig, previous_mode: bool = False) -> None:
        """``previous_mode``: leave the layout's three previous-controller entries (zero) for the env."""
        self.layout = ObservationLayout(sensor, robot, previous_mode)
        self.cfg = sensor
        self._inv_v = 1.0 / robot.v_max
        self._inv_w = 1.0 / robot.w_max
        self._beam_dirs = np.ascontiguousarray(self.layout.beam_directions.T)  # (2, n) robot frame
        self._rot = np.empty((2, 2))
        self._world_dirs = np.empty_like(self._beam_dirs)
        self._obstacle_start = 6
        self._lidar_start = 6 + 4 * sensor.n_obstacles

    def set_scene(
        self, obstacles: np.ndarray, goal: tuple[float, float], bounds: tuple[float, ...], robot_radius: float
    ) -> None:
        """Cache the episode's geometry: obstacles (N, 3) [m], goal [m], bounds [m], robot radius [m]."""
        cfg = self.cfg  # the radii were checked against radius_scale (validation.representable)
        self._centres = np.ascontiguousarray(obstacles[:, :2], dtype=float)
        self._radii = np.ascontiguousarray(obstacles[:, 2], dtype=float)
        self._radii_sq = self._radii**2
        self._slot_values = np.empty((len(obstacles), 4))
        self._slot_values[:, 2] = self._radii / cfg.radius_scale
        self._slot_values[:, 3] = 1.0
        self._goal = goal
        self._bounds = bounds
        self._radius_feature = robot_radius / cfg.radius_scale
        self._n = len(obstacles)

    def observe(self, x: float, y: float, theta: float, v: float, w: float) -> tuple[np.ndarray, float, float]:
        """Observation (float32, in [-1, 1]), distance [m] to the nearest obstacle surface, goal distance [m].

        Written as a handful of whole-array numpy operations: this runs every env step.
        """
        cfg = self.cfg
        c, s = math.cos(theta), math.sin(theta)
        out = np.zeros(self.layout.size, dtype=np.float32)
        gx, gy = self._goal[0] - x, self._goal[1] - y
        goal_distance = math.hypot(gx, gy)
        out[0] = min(goal_distance / cfg.goal_range, 1.0)
        if goal_distance > 0.0:
            out[1] = (c * gx + s * gy) / goal_distance
            out[2] = (c * gy - s * gx) / goal_distance
        else:
            out[1] = 1.0
        out[3] = v * self._inv_v
        out[4] = w * self._inv_w
        out[5] = self._radius_feature

        rot = self._rot  # robot -> world rotation, filled in place (no array built per step)
        rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1] = c, -s, s, c
        # Beam directions in the world frame; the 1e-300 shift keeps an exactly axis-aligned
        # beam from dividing by zero without changing any other value.
        world_dirs = np.matmul(rot, self._beam_dirs, out=self._world_dirs)
        inv_dirs = 1.0 / (world_dirs + 1e-300)
        x0, y0, x1, y1 = self._bounds
        # Range to the lower and upper wall of each axis along each beam; inside the arena the
        # positive one is ahead, and the nearer axis is hit first.
        inv_x, inv_y = inv_dirs[0], inv_dirs[1]
        lidar = np.minimum(
            np.maximum((x0 - x) * inv_x, (x1 - x) * inv_x), np.maximum((y0 - y) * inv_y, (y1 - y) * inv_y)
        )

        nearest_surface = math.inf
        if self._n:
            rel = self._centres - (x, y)
            along = rel @ world_dirs  # (N, n): projection of each centre on each beam
            rx, ry = rel[:, 0], rel[:, 1]
            offset_sq = (rx * rx + ry * ry) - self._radii_sq  # |p|^2 - r^2
            # A beam hits a circle ahead iff its projection exceeds the tangent length; the hit is
            # the nearer root of |t d - p| = r.
            ahead = along >= np.sqrt(np.maximum(offset_sq, 0.0))[:, None]
            hit = along - np.sqrt(np.maximum(along * along - offset_sq[:, None], 0.0))
            np.minimum(lidar, np.minimum.reduce(hit, axis=0, where=ahead, initial=np.inf), out=lidar)
            surface = np.sqrt(offset_sq + self._radii_sq) - self._radii
            order = surface.argsort(kind="stable")
            nearest_surface = float(surface[order[0]])
            self._fill_slots(out, rel, surface, order, rot)
        np.minimum(np.maximum(lidar, 0.0, out=lidar), cfg.lidar_range, out=lidar)
        out[self._lidar_start : self._lidar_start + cfg.n_beams] = lidar * (1.0 / cfg.lidar_range)
        return out, nearest_surface, goal_distance

    def _fill_slots(
        self, out: np.ndarray, rel: np.ndarray, surface: np.ndarray, order: np.ndarray, rot: np.ndarray
    ) -> None:
        """Write the k nearest obstacles within lidar range (robot frame) into their slots."""
        order = order[: self.cfg.n_obstacles]
        if not len(order):
            return
        if surface[order[-1]] > self.cfg.lidar_range:
            order = order[surface[order] <= self.cfg.lidar_range]
        table = self._slot_values  # columns 2-3 (radius, mask) are fixed per scene
        table[:, :2] = rel @ (rot * (1.0 / self.cfg.position_scale))
        out[self._obstacle_start : self._obstacle_start + 4 * len(order)] = table[order].ravel()
