"""The pymunk world: a kinematic robot disc among static circle obstacles.

The Space is rebuilt from the scenario at every reset, which keeps rollouts reproducible
(pymunk is deterministic single-threaded). The robot is a kinematic body: pymunk integrates its
pose from the commanded velocity, and obstacles never push it, so the unicycle constraint
(no sideways slip) holds exactly.

Collision detection is *swept* over the path the unicycle actually drives. Every substep the
body moves along the chord of the exact unicycle arc, so it lands exactly on the unicycle's
solution. Contact is then tested against that arc:

* nearly straight (|w h| < 1e-9 rad, the arc within 1e-11 m of the chord): pymunk's
  ``Space.segment_query_first`` of the disc along the chord;
* turning: pymunk's ``segment_query`` along the chord with the radius inflated by the arc's
  largest distance from the chord finds every obstacle the arc could touch, and
  :func:`mca_gym.batch.swept_arc_contact` (the batched core's kernel) gives the exact first
  contact on the arc. On contact the robot stops at that point of the arc.

So no speed, turn rate, dt or substep count tunnels through a thin obstacle, and a disc that
only the chord would touch is not stopped.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from mca_gym.batch import SAGITTA_SLACK, swept_arc_contact
from mca_gym.robot import SMALL_TURN, arc_sagitta, unicycle_displacement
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
        self._obstacles = scenario.obstacle_array
        self._index: dict[pymunk.Shape, int] = {}
        for i, (ox, oy, r) in enumerate(scenario.obstacles):
            shape = pymunk.Circle(self.space.static_body, r, offset=(ox, oy))
            shape.filter = pymunk.ShapeFilter(categories=_OBSTACLE_CATEGORY)
            self.space.add(shape)
            self._index[shape] = i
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
            first touching point of the arc, and the remaining substeps are skipped.
        """
        h = dt / substeps
        body, space = self.body, self.space
        body.angular_velocity = w
        start = body.position
        travelled = 0.0
        for _ in range(substeps):
            theta = body.angle
            dx, dy = unicycle_displacement(theta, v, w, h)
            body.velocity = (dx / h, dy / h)
            space.step(h)
            end = body.position
            if abs(w * h) < SMALL_TURN:
                hit = space.segment_query_first(start, end, self._radius, self._query_filter)
                if hit is not None:
                    body.position = start + (end - start) * hit.alpha
                    return self._stop(travelled + math.hypot(dx, dy) * hit.alpha)
            else:
                alpha = self._arc_contact(start, end, theta, v, w, h)
                if alpha < math.inf:
                    px, py = unicycle_displacement(theta, v, w, alpha * h)
                    body.position = (start.x + px, start.y + py)
                    body.angle = theta + w * (alpha * h)
                    return self._stop(travelled + math.hypot(px, py))
            travelled += math.hypot(dx, dy)
            start = end
        return False, travelled, (end.x, end.y, body.angle)

    def _arc_contact(self, start: pymunk.Vec2d, end: pymunk.Vec2d, theta: float, v: float, w: float, h: float) -> float:
        """First contact time fraction of the arc from ``start`` (the chord to ``end``); inf: none."""
        widen = arc_sagitta(v, w, h) + SAGITTA_SLACK  # every point of the arc is this close to the chord
        space_hits = self.space.segment_query(start, end, self._radius + widen, self._query_filter)
        if not space_hits:
            return math.inf
        rows = [self._index[hit.shape] for hit in space_hits]
        obstacles = self._obstacles[rows][None]
        alpha = swept_arc_contact(
            np.array([start.x]), np.array([start.y]), np.array([theta]), np.array([v]), np.array([w]), h,
            obstacles[..., :2], obstacles[..., 2], np.array([self._radius]), np.ones((1, len(rows)), bool),
        )  # fmt: skip
        return float(alpha[0])

    def _stop(self, travelled: float) -> tuple[bool, float, tuple[float, float, float]]:
        self.body.velocity = (0.0, 0.0)
        self.body.angular_velocity = 0.0
        return True, travelled, self.pose

    def inside_bounds(self, x: float, y: float) -> bool:
        """Whether the point (x, y) [m] (the robot centre) is inside the arena."""
        x0, y0, x1, y1 = self.scenario.bounds
        return x0 <= x <= x1 and y0 <= y <= y1
