"""The pymunk world: a kinematic robot disc among static circle obstacles.

The Space is rebuilt from the scenario at every reset, which keeps rollouts reproducible
(pymunk is deterministic single-threaded). The robot is a kinematic body: pymunk integrates its
pose from the commanded velocity, and obstacles never push it, so the unicycle constraint
(no sideways slip) holds exactly.

Collision detection is *swept*: every substep, the disc's straight motion from the previous to
the new position is tested with ``Space.segment_query_first`` with the robot radius, which
catches thin obstacles a discrete overlap test would step over at high speed or long dt. The
velocity given to pymunk is the chord of the exact unicycle arc over the substep, so the body
lands exactly on the unicycle's solution; the swept test follows that chord, which lies at most
``v w dt^2 / 8`` from the arc (1.25 mm at the defaults, one substep).
"""

from __future__ import annotations

import math

import pymunk

from mca_gym.robot import unicycle_displacement
from mca_gym.scenarios import Scenario

_ROBOT_CATEGORY = 0b01
_OBSTACLE_CATEGORY = 0b10


class World:
    """pymunk Space of one scenario. ``step`` moves the robot and reports contact."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.space = pymunk.Space()
        self.body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        x, y, theta = scenario.start
        self.body.position = (x, y)
        self.body.angle = theta
        robot_shape = pymunk.Circle(self.body, scenario.robot_radius)
        robot_shape.filter = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY, mask=0)
        self.space.add(self.body, robot_shape)
        for ox, oy, r in scenario.obstacles:
            shape = pymunk.Circle(self.space.static_body, r, offset=(ox, oy))
            shape.filter = pymunk.ShapeFilter(categories=_OBSTACLE_CATEGORY)
            self.space.add(shape)
        self._query_filter = pymunk.ShapeFilter(mask=_OBSTACLE_CATEGORY)
        self._radius = scenario.robot_radius

    @property
    def pose(self) -> tuple[float, float, float]:
        """Robot (x [m], y [m], theta [rad]); theta is continuous (not wrapped)."""
        p = self.body.position
        return p.x, p.y, self.body.angle

    def step(self, v: float, w: float, dt: float, substeps: int) -> tuple[bool, float, tuple[float, float, float]]:
        """Drive at (v [m/s], w [rad/s]) for dt [s] in ``substeps`` pymunk steps.

        Returns:
            (collided, distance travelled [m], new pose). On contact the robot stops at the
            first touching point of the sweep, and the remaining substeps are skipped.
        """
        h = dt / substeps
        body, space = self.body, self.space
        body.angular_velocity = w
        start = body.position
        travelled = 0.0
        for _ in range(substeps):
            dx, dy = unicycle_displacement(body.angle, v, w, h)
            body.velocity = (dx / h, dy / h)
            space.step(h)
            end = body.position
            hit = space.segment_query_first(start, end, self._radius, self._query_filter)
            if hit is not None:
                body.position = start + (end - start) * hit.alpha
                body.velocity = (0.0, 0.0)
                body.angular_velocity = 0.0
                return True, travelled + math.hypot(dx, dy) * hit.alpha, self.pose
            travelled += math.hypot(dx, dy)
            start = end
        return False, travelled, (end.x, end.y, body.angle)

    def inside_bounds(self, x: float, y: float) -> bool:
        """Whether the point (x, y) [m] (the robot centre) is inside the arena."""
        x0, y0, x1, y1 = self.scenario.bounds
        return x0 <= x <= x1 and y0 <= y <= y1
