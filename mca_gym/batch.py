"""The batched core's kernels: N worlds in arrays, the same geometry as the single env, compiled.

Every shape is a circle or a box, so the batched core computes exactly what pymunk and
:class:`mca_gym.sensors.Sensors` compute for one world (tests hold each pair together):

* :func:`unicycle_chord`: :func:`mca_gym.robot.unicycle_displacement` (compiled there) row by row;
* :func:`swept_contact`: pymunk's ``segment_query_first`` of a disc against circles (Chipmunk's
  ``cpShapeSegmentQuery``: contact at alpha 0 when the start already touches, else the first
  root of the swept-circle quadratic in [0, 1));
* :func:`swept_arc_contact`: the same disc driven along the exact unicycle arc (the single env
  calls it too, on the obstacles pymunk's inflated chord query finds);
* :func:`sweep`: the substeps of :meth:`mca_gym.world.World.step` built from those two;
* :func:`drive`: a control step of N robots: :func:`mca_gym.robot.limit_command`, the sweep and
  :meth:`mca_gym.world.World.inside_bounds`;
* :func:`settle`: what a step means, per world: the counts of :func:`mca_gym.metrics.track_step`,
  the outcome flags and the reward terms of :func:`mca_gym.rewards.step_terms`, the single env's
  own compiled functions.

The observation of N worlds is :class:`mca_gym.sensors.BatchSensors`; the counts of N episodes
live in :class:`mca_gym.metrics.BatchTracker`.

Obstacles are held padded to the largest count among the worlds (``valid`` masks the padding),
or given once for every row with a leading dimension of 1 (a planner testing many motions of one
robot). Each row is computed on its own, so the result for one world never depends on the
others in the batch. The loops are compiled with numba (``error_model="numpy"``: a division by
zero gives inf or nan, as in NumPy, which the contact tests below read as "no contact").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mca_gym.metrics import track_step
from mca_gym.rewards import step_terms
from mca_gym.robot import SMALL_TURN, arc_sagitta, limit_command, unicycle_displacement

_jit = njit(cache=True, error_model="numpy")

SAGITTA_SLACK = 1e-9
"""Added to the sagitta in the broad phase [m], so float rounding never hides a candidate."""


@_jit
def _segment_circle(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, r: float, rr: float) -> float:
    """Chipmunk's ``cpShapeSegmentQuery`` of a disc of radius rr swept from a to b against circle (c, r)."""
    dax, day = ax - cx, ay - cy
    if math.sqrt(dax * dax + day * day) - r <= rr:  # the point query at the start comes first
        return 0.0
    dbx, dby = bx - cx, by - cy
    rsum = r + rr
    aa = dax * dax + day * day
    ab = dax * dbx + day * dby
    qa = aa - 2.0 * ab + (dbx * dbx + dby * dby)
    qb = ab - aa
    det = qb * qb - qa * (aa - rsum * rsum)
    if det >= 0.0:
        t = (-qb - math.sqrt(det)) / qa
        if t >= 0.0 and t < 1.0:
            return t
    return math.inf


@_jit
def _arc_circle(
    x: float, y: float, theta: float, v: float, w: float, h: float, ox: float, oy: float, r: float, rr: float
) -> float:
    """First contact time fraction of a disc (radius rr) driven on the arc at (v, w != 0) for h with circle (o, r)."""
    dx, dy = x - ox, y - oy
    if math.sqrt(dx * dx + dy * dy) - r <= rr:  # the start check comes first
        return 0.0
    signed = v / w  # signed radius of the arc [m]
    rho = abs(signed)
    px, py = signed * math.sin(theta), -signed * math.cos(theta)  # start - C
    qx, qy = ox - (x - px), oy - (y - py)  # O - C
    oc = math.sqrt(qx * qx + qy * qy)
    reach = r + rr
    q = oc - rho
    if not (rho > 0.0 and oc > 0.0 and reach >= abs(q)):
        return math.inf
    half = 2.0 * math.asin(math.sqrt(min(max((reach - q) * (reach + q) / (4.0 * rho * oc), 0.0), 1.0)))
    # signed angle from the nearest point (direction of O) to the start, in the sense of travel
    offset = math.atan2(qx * py - qy * px, qx * px + qy * py)
    if w < 0:
        offset = -offset
    if abs(offset) <= half:
        return 0.0
    ahead = -half - offset if offset < -half else 2.0 * math.pi - half - offset
    alpha = ahead / (abs(w) * h)
    return alpha if alpha < 1.0 else math.inf


@_jit
def unicycle_chord(theta: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact displacement [m] over dt [s] at constant (v, w) from heading theta, (N,) arrays."""
    dx, dy = np.empty(len(theta)), np.empty(len(theta))
    for n in range(len(theta)):
        dx[n], dy[n] = unicycle_displacement(theta[n], v[n], w[n], dt)
    return dx, dy


@_jit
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
    alpha = np.full(len(ax), math.inf)
    shared = len(radii) == 1
    for n in range(len(ax)):
        k = 0 if shared else n
        for i in range(radii.shape[1]):
            if valid[k, i]:
                a = _segment_circle(ax[n], ay[n], bx[n], by[n], centres[k, i, 0], centres[k, i, 1], radii[k, i],
                                    robot_radius[n])  # fmt: skip
                alpha[n] = min(alpha[n], a)
    return alpha


@_jit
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
    alpha = np.full(len(x), math.inf)
    shared = len(radii) == 1
    for n in range(len(x)):
        k = 0 if shared else n
        for i in range(radii.shape[1]):
            if valid[k, i]:
                a = _arc_circle(x[n], y[n], theta[n], v[n], w[n], h, centres[k, i, 0], centres[k, i, 1],
                                radii[k, i], robot_radius[n])  # fmt: skip
                alpha[n] = min(alpha[n], a)
    return alpha


@_jit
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

    Arguments as :func:`swept_arc_contact`. Rows turning by less than ``SMALL_TURN`` rad take
    :func:`swept_contact` on their chord (from x to x + the chord), the others
    :func:`swept_arc_contact`.
    """
    alpha = np.full(len(x), math.inf)
    shared = len(radii) == 1
    for n in range(len(x)):
        k = 0 if shared else n
        straight = abs(w[n] * h) < SMALL_TURN
        if straight:
            dx, dy = unicycle_displacement(theta[n], v[n], w[n], h)
        for i in range(radii.shape[1]):
            if not valid[k, i]:
                continue
            cx, cy, r = centres[k, i, 0], centres[k, i, 1], radii[k, i]
            if straight:
                a = _segment_circle(x[n], y[n], x[n] + dx, y[n] + dy, cx, cy, r, robot_radius[n])
            else:
                a = _arc_circle(x[n], y[n], theta[n], v[n], w[n], h, cx, cy, r, robot_radius[n])
            alpha[n] = min(alpha[n], a)
    return alpha


@_jit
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
    contact comes from the swept disc on the chord when the substep turns by less than
    ``SMALL_TURN`` rad, else from the exact arc against the circles that the chord, widened by
    the arc's sagitta, touches (the broad phase the single env runs in pymunk); on contact the
    robot stops there.
    """
    h = dt / substeps
    collided = np.zeros(len(pose), dtype=np.bool_)
    travelled = np.zeros(len(pose))
    for n in range(len(pose)):
        if not active[n]:
            continue
        vn, wn, rr = v[n], w[n], robot_radius[n]
        straight = abs(wn * h) < SMALL_TURN
        widen = 0.0 if straight else arc_sagitta(vn, wn, h) + SAGITTA_SLACK
        for _ in range(substeps):
            x, y, theta = pose[n, 0], pose[n, 1], pose[n, 2]
            dx, dy = unicycle_displacement(theta, vn, wn, h)
            ex, ey = x + (dx / h) * h, y + (dy / h) * h  # pymunk: p + v dt with v = chord / h
            alpha = math.inf
            for i in range(radii.shape[1]):
                if not valid[n, i]:
                    continue
                cx, cy, r = centres[n, i, 0], centres[n, i, 1], radii[n, i]
                broad = _segment_circle(x, y, ex, ey, cx, cy, r, rr + widen)
                if straight:  # unwidened on straight rows: exact
                    alpha = min(alpha, broad)
                elif broad < math.inf:  # the exact arc only where the arc could touch this circle
                    alpha = min(alpha, _arc_circle(x, y, theta, vn, wn, h, cx, cy, r, rr))
            step_length = math.hypot(dx, dy)
            if alpha == math.inf:
                pose[n, 0], pose[n, 1], pose[n, 2] = ex, ey, theta + wn * h
                travelled[n] += step_length
                continue
            if straight:
                pose[n, 0], pose[n, 1] = x + (ex - x) * alpha, y + (ey - y) * alpha
                travelled[n] += step_length * alpha
                pose[n, 2] = theta + wn * h
            else:
                px, py = unicycle_displacement(theta, vn, wn, alpha * h)  # the arc up to the contact
                pose[n, 0], pose[n, 1] = x + px, y + py
                travelled[n] += math.hypot(px, py)
                pose[n, 2] = theta + wn * (alpha * h)
            collided[n] = True
            break
    return collided, travelled


@_jit
def drive(
    pose: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    v_cmd: np.ndarray,
    w_cmd: np.ndarray,
    limits: tuple[float, float, float, float],
    dt: float,
    substeps: int,
    centres: np.ndarray,
    radii: np.ndarray,
    robot_radius: np.ndarray,
    valid: np.ndarray,
    bounds: np.ndarray,
    active: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One control step of the worlds of ``active``: limit the commands, :func:`sweep`, test the bounds.

    ``v``, ``w`` (N,) hold the applied speeds [m/s, rad/s] and are updated in place from the
    commands (N,) by :func:`mca_gym.robot.limit_command` with ``limits`` = (v_max, w_max, a_max,
    alpha_max); ``pose`` (N, 3) as :func:`sweep`; bounds (N, 4) [m]. Returns (collided,
    distance travelled [m], centre inside its arena) per world; the rows outside ``active`` are
    untouched and report (False, 0, True).
    """
    v_max, w_max, a_max, alpha_max = limits
    for n in range(len(pose)):
        if active[n]:
            v[n], w[n] = limit_command(v[n], w[n], v_cmd[n], w_cmd[n], dt, v_max, w_max, a_max, alpha_max)
    collided, travelled = sweep(pose, v, w, dt, substeps, centres, radii, robot_radius, valid, active)
    inside = np.ones(len(pose), dtype=np.bool_)
    for n in range(len(pose)):
        x, y = pose[n, 0], pose[n, 1]
        inside[n] = bounds[n, 0] <= x <= bounds[n, 2] and bounds[n, 1] <= y <= bounds[n, 3]
    return collided, travelled, inside


@_jit
def settle(
    active: np.ndarray,
    collided: np.ndarray,
    inside: np.ndarray,
    travelled: np.ndarray,
    w: np.ndarray,
    previous: np.ndarray,
    distance: np.ndarray,
    clearance: np.ndarray,
    narrow: np.ndarray,
    goal_radius: float,
    weights: tuple[float, float, float, float, float, float, float],
    w_threshold: float,
    counts: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    flags: tuple[np.ndarray, np.ndarray, np.ndarray],
    terms: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """What the step of :func:`drive` means in the worlds of ``active``, as the single env's ``_advance``.

    Updates in place the counts (steps, path length [m], steering reversals, last steering
    sign) by :func:`mca_gym.metrics.track_step` and the flags (success, collision, out of
    bounds) of :class:`mca_gym.metrics.BatchTracker`, and writes terms (T, N) with T >= 6: rows
    0-5 the :func:`mca_gym.rewards.step_terms` of each world (``weights``: ``rewards.weights_of``),
    0 outside ``active``. ``previous`` and ``distance`` are the goal distances before and after
    the step [m], ``clearance`` the gap [m] from the disc to the nearest obstacle surface after
    it, ``narrow`` the :func:`mca_gym.rewards.narrow_gap_factor` after it. Returns (terminated
    (N,): reached the goal, touched an obstacle or left the arena; the sum of terms 0-5 (N,),
    left to right).
    """
    steps, path_length, reversals, last_sign = counts
    success, collision, out_of_bounds = flags
    p, t, c, g, x, x_distance, ng = weights
    terminated = np.zeros(len(active), dtype=np.bool_)
    reward = np.zeros(len(active))
    for n in range(len(active)):
        if not active[n]:
            terms[:6, n] = 0.0
            continue
        steps[n], path_length[n], reversals[n], last_sign[n] = track_step(
            steps[n], path_length[n], reversals[n], last_sign[n], travelled[n], w[n], w_threshold
        )
        collision[n] = collided[n]
        out_of_bounds[n] = not collided[n] and not inside[n]
        failed = collision[n] or out_of_bounds[n]
        success[n] = not failed and distance[n] <= goal_radius
        terms[0, n], terms[1, n], terms[2, n], terms[3, n], terms[4, n], terms[5, n] = step_terms(
            p, t, c, g, x, x_distance, ng, previous[n], distance[n], failed, success[n], clearance[n], narrow[n]
        )
        terminated[n] = success[n] or failed
        reward[n] = terms[0, n] + terms[1, n] + terms[2, n] + terms[3, n] + terms[4, n] + terms[5, n]
    return terminated, reward
