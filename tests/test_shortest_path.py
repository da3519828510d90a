import math

import numpy as np
import pytest

from mca_gym import sample_scenario
from mca_gym.planning.shortest_path import shortest_path


def test_no_obstacle_is_the_straight_segment():
    path = shortest_path((1.0, 2.0), (4.0, 6.0), np.empty((0, 3)), 0.2)
    assert path.length == pytest.approx(5.0)
    np.testing.assert_allclose(path.points, [[1.0, 2.0], [4.0, 6.0]])


@pytest.mark.parametrize("a, r, clearance", [(3.0, 0.8, 0.2), (5.0, 1.0, 0.0), (1.5, 0.3, 0.5)])
def test_one_circle_centred_on_the_line(a, r, clearance):
    R = r + clearance
    expected = 2.0 * math.sqrt(a * a - R * R) + R * (math.pi - 2.0 * math.acos(R / a))
    path = shortest_path((-a, 0.0), (a, 0.0), np.array([[0.0, 0.0, r]]), clearance)
    assert path.length == pytest.approx(expected, rel=1e-12)
    assert _polyline_length(path.points) == pytest.approx(expected, rel=1e-3)


def test_overlapping_wall_of_circles_is_walked_around_or_blocked_by_bounds():
    wall = np.array([[0.0, 0.0, 0.8], [0.0, 1.5, 0.8], [0.0, -1.5, 0.8]])
    free = shortest_path((-3.0, 0.0), (3.0, 0.0), wall, 0.2)
    assert math.isfinite(free.length)
    assert not math.isfinite(shortest_path((-3.0, 0.0), (3.0, 0.0), wall, 0.2, bounds=(-5, -2, 5, 2)).length)


def test_start_inside_an_inflated_obstacle_has_no_path():
    assert shortest_path((0.0, 0.9), (5.0, 0.0), np.array([[0.0, 0.0, 0.8]]), 0.2).length == math.inf


@pytest.mark.parametrize("seed", range(8))
def test_against_an_independent_dense_grid_search(seed):
    scipy_graph = pytest.importorskip("scipy.sparse.csgraph")
    from scipy.sparse import coo_matrix

    s = sample_scenario(np.random.default_rng(seed))
    obstacles, clearance = s.obstacle_array, s.robot_radius
    exact = shortest_path(s.start[:2], s.goal, obstacles, clearance, s.bounds)
    assert exact.feasible
    _assert_collision_free(exact.points, obstacles, clearance, s.bounds)

    # 16-connected grid at 5 cm; edges sampled every centimetre. A feasible grid path bounds the
    # optimum from above; its discretisation overhead is a few percent.
    h = 0.05
    xs = np.arange(0.0, 10.0 + 1e-9, h)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    n = len(xs)
    moves = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]
    rows, cols, weights = [], [], []
    index = np.arange(n * n).reshape(n, n)
    for di, dj in moves:
        i0, i1 = max(0, -di), n - max(0, di)
        j0, j1 = max(0, -dj), n - max(0, dj)
        a = index[i0:i1, j0:j1].ravel()
        b = index[i0 + di : i1 + di, j0 + dj : j1 + dj].ravel()
        ok = np.ones(len(a), dtype=bool)
        for t in np.linspace(0.0, 1.0, 12):
            q = pts[a] * (1 - t) + pts[b] * t
            d = np.hypot(q[:, None, 0] - obstacles[None, :, 0], q[:, None, 1] - obstacles[None, :, 1])
            ok &= np.all(d >= obstacles[None, :, 2] + clearance, axis=1)
        rows.append(a[ok])
        cols.append(b[ok])
        weights.append(np.full(ok.sum(), h * math.hypot(di, dj)))
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n * n, n * n))
    start = index[int(round(s.start[0] / h)), int(round(s.start[1] / h))]
    goal = index[int(round(s.goal[0] / h)), int(round(s.goal[1] / h))]
    grid = scipy_graph.dijkstra(graph.tocsr(), directed=False, indices=start)[goal]
    snap = math.dist(s.start[:2], pts[start]) + math.dist(s.goal, pts[goal])
    assert exact.length <= grid + snap + 1e-3
    assert grid <= 1.04 * exact.length + snap


def _polyline_length(points):
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def _assert_collision_free(points, obstacles, clearance, bounds):
    dense = []
    for p, q in zip(points[:-1], points[1:], strict=True):
        dense.append(p + np.linspace(0, 1, 50)[:, None] * (q - p))
    dense = np.concatenate(dense)
    d = np.hypot(dense[:, None, 0] - obstacles[None, :, 0], dense[:, None, 1] - obstacles[None, :, 1])
    # arcs are sampled as chords, which cut inside the circle by at most R (1 - cos(dtheta / 2))
    assert np.all(d >= obstacles[None, :, 2] + clearance - 2e-3)
    x0, y0, x1, y1 = bounds
    assert np.all(
        (dense[:, 0] >= x0 - 1e-9)
        & (dense[:, 0] <= x1 + 1e-9)
        & (dense[:, 1] >= y0 - 1e-9)
        & (dense[:, 1] <= y1 + 1e-9)
    )


def _free(point, obstacles):
    return np.min(np.hypot(*(obstacles[:, :2] - point).T) - obstacles[:, 2]) > 0


def _ring(centre, radius, count, disc):
    angles = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    return np.c_[centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles), np.full(count, disc)]


def test_connectivity_shortcut_never_contradicts_the_exact_solver():
    from mca_gym.planning.shortest_path import provably_connected

    bounds = (0, 0, 10, 10)
    rng = np.random.default_rng(0)
    proven = tested = separated = 0
    for trial in range(1800):
        kind = trial % 3
        if kind == 0:  # scattered discs
            obstacles = np.c_[rng.uniform(0, 10, (6, 2)), rng.uniform(0.3, 1.6, 6)]
        elif kind == 1:  # chains of overlapping discs, some closing on themselves or on a wall
            centres = rng.uniform(0, 10, (10, 2))
            for k in range(1, 10):
                if rng.random() < 0.7:
                    angle = rng.uniform(-np.pi, np.pi)
                    centres[k] = centres[k - 1] + 0.9 * np.array([np.cos(angle), np.sin(angle)])
            obstacles = np.c_[centres, rng.uniform(0.3, 1.6, 10)]
        else:  # rings, closed or with gaps, anywhere (also across walls and corners)
            centre = rng.uniform(0, 10, 2)
            ring = _ring(centre, rng.uniform(0.8, 2.5), int(rng.integers(6, 14)), rng.uniform(0.3, 0.8))
            obstacles = ring[rng.random(len(ring)) < 0.9]
            if not len(obstacles):
                continue
        start, goal = rng.uniform(0, 10, 2), rng.uniform(0, 10, 2)
        if kind == 2 and rng.random() < 0.5:
            start = np.clip(centre + rng.normal(0.0, 0.3, 2), 0.0, 10.0)  # inside the ring
        if not (_free(start, obstacles) and _free(goal, obstacles)):
            continue
        tested += 1
        feasible = shortest_path(start, goal, obstacles, 0.0, bounds).feasible
        separated += not feasible
        if provably_connected(start, goal, obstacles[:, :2], obstacles[:, 2], bounds):
            proven += 1
            assert feasible
    assert tested > 900 and proven > 500 and separated > 50


def test_connectivity_shortcut_fills_a_ring_only_when_start_and_goal_are_outside_its_box():
    from mca_gym.planning.shortest_path import provably_connected

    bounds = (0, 0, 10, 10)
    ring = _ring((5.0, 5.0), 1.5, 10, 0.6)  # closed: its neighbours overlap
    assert not provably_connected((5.0, 5.0), (9.0, 9.0), ring[:, :2], ring[:, 2], bounds)
    assert not shortest_path((5.0, 5.0), (9.0, 9.0), ring, 0.0, bounds).feasible
    assert provably_connected((0.5, 0.5), (9.0, 9.0), ring[:, :2], ring[:, 2], bounds)
    assert shortest_path((0.5, 0.5), (9.0, 9.0), ring, 0.0, bounds).feasible
    # inside the ring's box but outside the ring: connected, yet not proven (the test is only sufficient)
    corner = (3.05, 3.05)
    assert _free(np.array(corner), ring) and shortest_path(corner, (9.0, 9.0), ring, 0.0, bounds).feasible
    assert not provably_connected(corner, (9.0, 9.0), ring[:, :2], ring[:, 2], bounds)


def test_connectivity_shortcut_fills_a_pocket_against_one_wall_but_not_a_barrier():
    from mca_gym.planning.shortest_path import provably_connected

    bounds = (0, 0, 10, 10)
    pocket = _ring((0.5, 5.0), 1.6, 12, 0.6)  # crosses the left wall only: a pocket against it
    assert not provably_connected((0.4, 5.0), (9.0, 9.0), pocket[:, :2], pocket[:, 2], bounds)
    assert not shortest_path((0.4, 5.0), (9.0, 9.0), pocket, 0.0, bounds).feasible
    assert provably_connected((9.0, 1.0), (9.0, 9.0), pocket[:, :2], pocket[:, 2], bounds)
    # a chain from the left wall to the right one: start and goal lie outside its box, on either side
    barrier = np.c_[np.linspace(0.0, 10.0, 12), np.full(12, 5.0), np.full(12, 0.6)]
    assert not provably_connected((5.0, 1.0), (5.0, 9.0), barrier[:, :2], barrier[:, 2], bounds)
    assert not shortest_path((5.0, 1.0), (5.0, 9.0), barrier, 0.0, bounds).feasible


def test_connectivity_shortcut_sees_a_cut_off_corner():
    from mca_gym.planning.shortest_path import provably_connected

    # crosses the left and bottom walls but leaves the corner (0, 0) outside: a pocket is cut off
    corner_cut = np.array([[1.0, 1.0, 1.2]])
    assert not provably_connected((0.1, 0.1), (5.0, 5.0), corner_cut[:, :2], corner_cut[:, 2], (0, 0, 10, 10))
    assert not shortest_path((0.1, 0.1), (5.0, 5.0), corner_cut, 0.0, (0, 0, 10, 10)).feasible


def test_disjoint_sets_merge_and_see_cycles():
    from mca_gym.disjoint_sets import DisjointSets

    sets = DisjointSets(4)
    assert sets.join(0, 1) and sets.join(1, 2)
    assert not sets.join(2, 0)  # closes the cycle 0-1-2
    assert sets.root(0) == sets.root(2) != sets.root(3)
