"""The batched core's kernels: N worlds in numpy arrays, the same geometry as the single env.

Every shape is a circle or a box, so the batched core computes exactly what pymunk and
:class:`mca_gym.sensors.Sensors` compute for one world (tests hold each pair together):

* :func:`unicycle_chord`: the exact arc displacement of :func:`mca_gym.robot.unicycle_displacement`;
* :func:`limit_commands`: the saturation and acceleration limits of :func:`mca_gym.robot.limit_command`;
* :func:`swept_contact`: pymunk's ``segment_query_first`` of a disc against circles (Chipmunk's
  ``cpShapeSegmentQuery``: contact at alpha 0 when the start already touches, else the first
  root of the swept-circle quadratic in [0, 1));
* :func:`swept_arc_contact`: the same disc driven along the exact unicycle arc (the single env
  calls it too, on the obstacles pymunk's inflated chord query finds);
* :func:`sweep`: the substeps of :meth:`mca_gym.world.World.step` built from those two;
* :class:`BatchSensors`: the observation of ``Sensors.observe`` for N poses at once.

The bookkeeping of N episodes is :class:`mca_gym.metrics.BatchTracker`.

Obstacles are held padded to the largest count among the worlds (``valid`` masks the padding).
Only elementwise operations and reductions along the obstacle or beam axes are used, so the
result for one world never depends on the others in the batch.
"""

from __future__ import annotations

import math

import numpy as np

from mca_gym.config import RobotConfig, SensorConfig
from mca_gym.ragged import expand
from mca_gym.robot import SMALL_TURN
from mca_gym.sensors import ObservationLayout


def unicycle_chord(theta: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact displacement [m] over dt [s] at constant (v, w) from heading theta, (N,) arrays."""
    turn = w * dt
    straight = np.abs(turn) < SMALL_TURN
    radius = v / np.where(straight, 1.0, w)  # the straight rows' arc is discarded below
    arc_x = radius * (np.sin(theta + turn) - np.sin(theta))
    arc_y = radius * (np.cos(theta) - np.cos(theta + turn))
    line_x, line_y = straight_chord(theta, v, w, dt)
    return np.where(straight, line_x, arc_x), np.where(straight, line_y, arc_y)


def straight_chord(theta: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The displacement [m] :func:`unicycle_chord` gives where the turn w dt is below ``SMALL_TURN``."""
    mid = theta + 0.5 * (w * dt)
    step = v * dt
    return step * np.cos(mid), step * np.sin(mid)


def limit_commands(
    v_prev: np.ndarray, w_prev: np.ndarray, v_cmd: np.ndarray, w_cmd: np.ndarray, dt: float, robot: RobotConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Applied (v [m/s], w [rad/s]) of N robots: v in [0, v_max], |w| <= w_max, then a_max and alpha_max over dt."""
    v = np.minimum(np.maximum(v_cmd, 0.0), robot.v_max)
    w = np.minimum(np.maximum(w_cmd, -robot.w_max), robot.w_max)
    dv, dw = robot.a_max * dt, robot.alpha_max * dt
    return v_prev + np.minimum(np.maximum(v - v_prev, -dv), dv), w_prev + np.minimum(np.maximum(w - w_prev, -dw), dw)


def swept_contact(
    ax: np.ndarray,
    ay: np.ndarray,
    bx: np.ndarray,
    by: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    robot_radius: np.ndarray,
    valid: np.ndarray,
) -> np.ndarray:
    """First contact alpha in [0, 1) of a disc swept from a to b against circles; inf: none.

    Args:
        ax: (N,) start x [m].
        ay: (N,) start y [m].
        bx: (N,) end x [m].
        by: (N,) end y [m].
        centres: (N, M, 2) circle centres [m] (or (1, M, 2): the same circles for every row).
        radii: (N, M) circle radii [m] (or (1, M)).
        robot_radius: (N,) disc radius [m].
        valid: (N, M) which circles exist (the rest is padding) (or (1, M)).
    """
    dax, day = ax[:, None] - centres[..., 0], ay[:, None] - centres[..., 1]
    dbx, dby = bx[:, None] - centres[..., 0], by[:, None] - centres[..., 1]
    rr = robot_radius[:, None]
    rsum = radii + rr
    aa = dax * dax + day * day
    ab = dax * dbx + day * dby
    qa = aa - 2.0 * ab + (dbx * dbx + dby * dby)
    qb = ab - aa
    det = qb * qb - qa * (aa - rsum * rsum)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (-qb - np.sqrt(det)) / qa
    swept = (det >= 0.0) & (t >= 0.0) & (t < 1.0)
    touching = np.sqrt(aa) - radii <= rr  # Chipmunk's point query at the start comes first
    alpha = np.where(touching, 0.0, np.where(swept, t, np.inf))
    return np.minimum.reduce(np.where(valid, alpha, np.inf), axis=1, initial=np.inf)


def swept_arc_contact(
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    h: float,
    centres: np.ndarray,
    radii: np.ndarray,
    robot_radius: np.ndarray,
    valid: np.ndarray,
) -> np.ndarray:
    """First contact time fraction in [0, 1) of a disc driven along the unicycle arc; inf: none.

    The centre moves on the circle of radius rho = |v / w| about C = (x - v/w sin theta,
    y + v/w cos theta) at angular rate w for h [s]. A circle O of radius r is touched where the
    distance from O to the centre is at most s = r + robot_radius: on the arc of the centre's
    circle within angle delta* = 2 asin(sqrt((s - q)(s + q) / (4 rho |OC|))), q = |OC| - rho, of
    the point nearest O. The contact is the first entry into that arc along the direction of w,
    or alpha 0 when the start already touches (as Chipmunk's query). Exact up to float rounding;
    rows turning by less than ``SMALL_TURN`` rad must use :func:`swept_contact` on the chord.

    Args:
        x: (N,) start x [m].
        y: (N,) start y [m].
        theta: (N,) start heading [rad].
        v: (N,) forward speed [m/s], held for h.
        w: (N,) angular speed [rad/s], held for h; nonzero.
        h: duration [s].
        centres: (N, M, 2) circle centres [m] (or (1, M, 2): the same circles for every row).
        radii: (N, M) circle radii [m] (or (1, M)).
        robot_radius: (N,) disc radius [m].
        valid: (N, M) which circles exist (the rest is padding) (or (1, M)).
    """
    # rows that do not turn (w = 0 among them) overflow here and are masked out by ``valid``
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        signed = v / w  # signed radius of the arc [m]
        rho = np.abs(signed)[:, None]
        px, py = signed * np.sin(theta), -signed * np.cos(theta)  # start - C
        cx, cy = x - px, y - py
        ox, oy = centres[..., 0] - cx[:, None], centres[..., 1] - cy[:, None]  # O - C
        oc = np.sqrt(ox * ox + oy * oy)
        reach = radii + robot_radius[:, None]
        q = oc - rho
        half = 2.0 * np.arcsin(np.sqrt(np.minimum(np.maximum((reach - q) * (reach + q) / (4.0 * rho * oc), 0.0), 1.0)))
        # signed angle from the nearest point (direction of O) to the start, in the sense of travel
        start_x, start_y = px[:, None], py[:, None]
        offset = np.arctan2(ox * start_y - oy * start_x, ox * start_x + oy * start_y)
        offset = np.where(w[:, None] < 0, -offset, offset)
        ahead = np.where(offset < -half, -half - offset, 2.0 * math.pi - half - offset)
        turn = (np.abs(w) * h)[:, None]
        alpha = ahead / turn
        possible = (rho > 0.0) & (oc > 0.0) & (reach >= np.abs(q))
        inside = possible & (np.abs(offset) <= half)
        enters = possible & (alpha < 1.0)
    dx, dy = x[:, None] - centres[..., 0], y[:, None] - centres[..., 1]
    touching = np.sqrt(dx * dx + dy * dy) - radii <= robot_radius[:, None]  # the start check comes first
    first = np.where(touching | inside, 0.0, np.where(enters, alpha, np.inf))
    return np.minimum.reduce(np.where(valid, first, np.inf), axis=1, initial=np.inf)


def unicycle_contact(
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    h: float,
    centres: np.ndarray,
    radii: np.ndarray,
    robot_radius: np.ndarray,
    valid: np.ndarray,
) -> np.ndarray:
    """First contact time fraction in [0, 1) of a disc driven at (v, w) for h [s]; inf: none.

    Arguments as :func:`swept_arc_contact`; the obstacles (``centres``, ``radii``, ``valid``) may
    also be given once for every row, with a leading dimension of 1 (a planner testing many motions
    of one robot). Rows turning by less than ``SMALL_TURN`` rad take :func:`swept_contact` on their
    chord, the others :func:`swept_arc_contact` (computed on every row, as rows never mix, and
    overwritten on the straight ones).
    """
    if not valid.any():  # nothing to touch (open space, or every obstacle out of reach)
        return np.full(len(x), np.inf)
    alpha = swept_arc_contact(x, y, theta, v, w, h, centres, radii, robot_radius, valid)
    chord = np.flatnonzero(np.abs(w * h) < SMALL_TURN)
    if len(chord):  # rows are independent: the straight ones are recomputed on their chord
        dx, dy = straight_chord(theta[chord], v[chord], w[chord], h)
        xs, ys = x[chord], y[chord]
        if len(valid) > 1:
            centres, radii, valid = centres[chord], radii[chord], valid[chord]
        alpha[chord] = swept_contact(xs, ys, xs + dx, ys + dy, centres, radii, robot_radius[chord], valid)
    return alpha


SAGITTA_SLACK = 1e-9
"""Added to the sagitta in the broad phase [m], so float rounding never hides a candidate."""


def arc_sagitta(v: np.ndarray | float, w: np.ndarray | float, h: float) -> np.ndarray:
    """Largest distance [m] of each arc driven at (v, w) for h [s] from its chord: :func:`mca_gym.robot.arc_sagitta`."""
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.abs(np.asarray(v, dtype=float) / np.asarray(w, dtype=float))
        turn = np.abs(np.asarray(w, dtype=float) * h)
        return np.where(turn <= math.pi, rho * (1.0 - np.cos(0.5 * turn)), 2.0 * rho)


def sweep(
    pose: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    dt: float,
    substeps: int,
    centres: np.ndarray,
    radii: np.ndarray,
    robot_radius: np.ndarray,
    valid: np.ndarray,
    active: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`mca_gym.world.World.step` for N worlds: drive (v, w) for dt in ``substeps``, stop at contact.

    ``pose`` (N, 3) is updated in place for the worlds of ``active``; returns (collided (N,),
    distance travelled (N,) [m]). Each substep moves along the chord of the arc as pymunk does;
    contact comes from :func:`swept_contact` on the chord when the substep turns by less than
    ``SMALL_TURN`` rad, else from :func:`swept_arc_contact` on the worlds whose chord, widened
    by :func:`arc_sagitta`, touches something (the broad phase the single env runs in pymunk);
    on contact the robot stops there.
    """
    h = dt / substeps
    moving = active.copy()
    collided = np.zeros(len(pose), dtype=bool)
    travelled = np.zeros(len(pose))
    straight = np.abs(w * h) < SMALL_TURN
    widen = np.where(straight, 0.0, arc_sagitta(v, w, h) + SAGITTA_SLACK)
    for _ in range(substeps):
        x, y, theta = pose[:, 0], pose[:, 1], pose[:, 2]
        dx, dy = unicycle_chord(theta, v, w, h)
        ex, ey = x + (dx / h) * h, y + (dy / h) * h  # pymunk: p + v dt with v = chord / h
        # broad phase (as the single env's pymunk query): the chord, widened by the arc's sagitta
        broad = swept_contact(x, y, ex, ey, centres, radii, robot_radius + widen, valid & moving[:, None])
        alpha = np.where(straight, broad, np.inf)  # unwidened on straight rows: exact
        near = np.flatnonzero(moving & ~straight & (broad < np.inf))
        if len(near):  # the exact arc only where the arc could touch something
            part = centres[near], radii[near], robot_radius[near], valid[near]
            alpha[near] = swept_arc_contact(x[near], y[near], theta[near], v[near], w[near], h, *part)
        hit = moving & (alpha < np.inf)
        a = np.where(hit, alpha, 1.0)
        px, py = unicycle_chord(theta, v, w, a * h) if hit.any() else (dx, dy)  # the arc up to the contact
        new_x = np.where(hit, np.where(straight, x + (ex - x) * a, x + px), ex)
        new_y = np.where(hit, np.where(straight, y + (ey - y) * a, y + py), ey)
        step_length = np.hypot(dx, dy)
        done = np.where(straight, step_length * a, np.hypot(px, py))
        travelled = np.where(moving, travelled + np.where(hit, done, step_length), travelled)
        pose[:, 0] = np.where(moving, new_x, x)
        pose[:, 1] = np.where(moving, new_y, y)
        turned = np.where(hit & ~straight, w * (a * h), w * h)
        pose[:, 2] = np.where(moving, theta + turned, theta)
        collided |= hit
        moving &= ~hit
    return collided, travelled


class BatchSensors:
    """``Sensors.observe`` for N worlds: goal, ego, k nearest obstacles and lidar, float32 in [-1, 1]."""

    def __init__(self, sensor: SensorConfig, robot: RobotConfig, previous_mode: bool = False) -> None:
        self.layout = ObservationLayout(sensor, robot, previous_mode)
        self.cfg = sensor
        self._inv_v = 1.0 / robot.v_max
        self._inv_w = 1.0 / robot.w_max
        self._beam_cos, self._beam_sin = self.layout.beam_directions.T
        self._lidar = self.layout.slices["lidar"]
        self._n_beams = sensor.n_beams
        self._per_beam = sensor.n_beams / (2.0 * math.pi)  # beams per radian
        self._reach = sensor.lidar_range * (1.0 + 1e-9) + 1e-9  # a circle farther away cannot lower a clipped range

    def observe(
        self,
        pose: np.ndarray,
        v: np.ndarray,
        w: np.ndarray,
        goal: np.ndarray,
        bounds: np.ndarray,
        robot_radius: np.ndarray,
        centres: np.ndarray,
        radii: np.ndarray,
        valid: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(obs (N, D) float32, nearest obstacle surface distance (N,) [m], goal distance (N,) [m]).

        pose (N, 3); v, w (N,); goal (N, 2); bounds (N, 4); robot_radius (N,); centres (N, M, 2),
        radii (N, M), valid (N, M).
        """
        cfg = self.cfg
        n = pose.shape[0]
        x, y, theta = pose[:, 0], pose[:, 1], pose[:, 2]
        c, s = np.cos(theta), np.sin(theta)
        out = np.zeros((n, self.layout.size), dtype=np.float32)
        gx, gy = goal[:, 0] - x, goal[:, 1] - y
        goal_distance = np.hypot(gx, gy)
        out[:, 0] = np.minimum(goal_distance / cfg.goal_range, 1.0)
        at_goal = goal_distance <= 0.0
        safe = np.where(at_goal, 1.0, goal_distance)
        out[:, 1] = np.where(at_goal, 1.0, (c * gx + s * gy) / safe)
        out[:, 2] = np.where(at_goal, 0.0, (c * gy - s * gx) / safe)
        out[:, 3] = v * self._inv_v
        out[:, 4] = w * self._inv_w
        out[:, 5] = robot_radius / cfg.radius_scale

        # beam directions in the world frame (N, B), walls first (as in Sensors.observe)
        dx = c[:, None] * self._beam_cos - s[:, None] * self._beam_sin
        dy = s[:, None] * self._beam_cos + c[:, None] * self._beam_sin
        inv_x, inv_y = 1.0 / (dx + 1e-300), 1.0 / (dy + 1e-300)
        x0, y0, x1, y1 = (bounds[:, k : k + 1] for k in range(4))
        xc, yc = x[:, None], y[:, None]
        lidar = np.minimum(
            np.maximum((x0 - xc) * inv_x, (x1 - xc) * inv_x), np.maximum((y0 - yc) * inv_y, (y1 - yc) * inv_y)
        )
        nearest = np.full(n, math.inf)
        if valid.shape[1]:
            rx, ry = centres[..., 0] - xc, centres[..., 1] - yc  # (N, M)
            radii_sq = radii * radii
            offset_sq = rx * rx + ry * ry - radii_sq
            surface = np.where(valid, np.sqrt(offset_sq + radii_sq) - radii, np.inf)
            nearest = surface.min(axis=1)
            self._cast(lidar, dx, dy, theta, rx, ry, radii, offset_sq, surface)
            self._fill_slots(out, rx, ry, radii, surface, c, s)
        np.minimum(np.maximum(lidar, 0.0, out=lidar), cfg.lidar_range, out=lidar)
        out[:, self._lidar] = lidar * (1.0 / cfg.lidar_range)
        return out, nearest, goal_distance

    def _cast(
        self,
        lidar: np.ndarray,
        dx: np.ndarray,
        dy: np.ndarray,
        theta: np.ndarray,
        rx: np.ndarray,
        ry: np.ndarray,
        radii: np.ndarray,
        offset_sq: np.ndarray,
        surface: np.ndarray,
    ) -> None:
        """Lower ``lidar`` (N, B) [m] to the circle hits, as ``Sensors.observe`` computes them, pair by pair.

        Only the (world, circle) pairs within lidar range, and of those only the beams within the
        circle's angular half-width asin(r / d) of its bearing (plus 1e-6 of a beam spacing), are
        computed: every other beam misses, or hits beyond the range the lidar is clipped to. Each
        hit is the same expression as the single env's, so the ranges are the same bits.
        """
        env, obstacle = np.nonzero(surface <= self._reach)  # padding is inf: never in range
        if not len(env):
            return
        px, py, off = rx[env, obstacle], ry[env, obstacle], offset_sq[env, obstacle]
        distance = np.sqrt(px * px + py * py)
        half = np.arcsin(np.minimum(radii[env, obstacle] / np.maximum(distance, 1e-300), 1.0))
        bearing = (np.arctan2(py, px) - theta[env]) * self._per_beam  # [beam spacings]
        first = np.ceil(bearing - half * self._per_beam - 1e-6).astype(np.int64)
        count = np.floor(bearing + half * self._per_beam + 1e-6).astype(np.int64) - first + 1
        count = np.clip(count, 0, self._n_beams)
        pair, beam = expand(first, count)
        beam %= self._n_beams
        cell = env[pair] * self._n_beams + beam
        along = px[pair] * dx.ravel()[cell]
        along += py[pair] * dy.ravel()[cell]
        off = off[pair]
        hit = along - np.sqrt(np.maximum(along * along - off, 0.0))
        ahead = along >= np.sqrt(np.maximum(off, 0.0))  # a circle is hit only ahead of the robot
        np.minimum.at(lidar.reshape(-1), cell[ahead], hit[ahead])

    def _fill_slots(
        self,
        out: np.ndarray,
        rx: np.ndarray,
        ry: np.ndarray,
        radii: np.ndarray,
        surface: np.ndarray,
        c: np.ndarray,
        s: np.ndarray,
    ) -> None:
        """The k nearest obstacles within lidar range (robot frame) into their slots; the rest stay zero."""
        cfg = self.cfg
        k = min(cfg.n_obstacles, surface.shape[1])
        if k == 0:
            return
        n, m = surface.shape
        order = np.argsort(surface, axis=1, kind="stable")[:, :k]
        flat = (order + m * np.arange(n)[:, None]).ravel()  # rows never mix: each row's own k columns
        near = surface.ravel()[flat] <= cfg.lidar_range  # padding is inf: never near
        sx, sy = rx.ravel()[flat].reshape(n, k), ry.ravel()[flat].reshape(n, k)
        cc, ss = c[:, None], s[:, None]
        slots = np.empty((n, k, 4))
        slots[..., 0] = (sx * cc + sy * ss) / cfg.position_scale
        slots[..., 1] = (sy * cc - sx * ss) / cfg.position_scale
        slots[..., 2] = radii.ravel()[flat].reshape(n, k) / cfg.radius_scale
        slots[..., 3] = 1.0
        slots[~near.reshape(n, k)] = 0.0
        out[:, 6 : 6 + 4 * k] = slots.reshape(out.shape[0], 4 * k)
