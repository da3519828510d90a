import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


def _random_case(rng: np.random.Generator, kind: int):
    """Obstacles, start, goal: scattered discs (some centred outside the arena), chains, rings, crowds."""
    centre = rng.uniform(0, 10, 2)
    if kind == 0:
        obstacles = np.c_[rng.uniform(-1, 11, (8, 2)), rng.uniform(0.3, 1.8, 8)]
    elif kind == 1:  # chains of overlapping discs, some closing on themselves or on a wall
        centres = rng.uniform(0, 10, (12, 2))
        for k in range(1, 12):
            if rng.random() < 0.75:
                angle = rng.uniform(-np.pi, np.pi)
                centres[k] = centres[k - 1] + rng.uniform(0.6, 1.4) * np.array([np.cos(angle), np.sin(angle)])
        obstacles = np.c_[centres, rng.uniform(0.3, 1.2, 12)]
    elif kind == 2:  # rings, closed or with gaps, anywhere (also across walls and corners)
        ring = _ring(centre, rng.uniform(0.8, 3.0), int(rng.integers(6, 16)), rng.uniform(0.3, 0.9))
        obstacles = ring[rng.random(len(ring)) < 0.9]
    else:
        obstacles = np.c_[rng.uniform(0, 10, (20, 2)), rng.uniform(0.2, 1.0, 20)]
    start, goal = rng.uniform(0, 10, 2), rng.uniform(0, 10, 2)
    if kind == 2 and rng.random() < 0.5:
        start = np.clip(centre + rng.normal(0.0, 0.3, 2), 0.0, 10.0)  # inside the ring
    return obstacles, start, goal


def test_connectivity_test_agrees_with_the_exact_solver():
    from mca_gym.connectivity import connected

    bounds = (0, 0, 10, 10)
    rng = np.random.default_rng(0)
    tested = separated = 0
    for trial in range(2400):
        obstacles, start, goal = _random_case(rng, trial % 4)
        inflation = float(rng.choice([0.0, 0.5]))
        if not len(obstacles):
            continue
        radii = obstacles[:, 2] + inflation
        feasible = shortest_path(start, goal, obstacles, inflation, bounds).feasible
        verdict = connected(start, goal, obstacles[:, :2], radii, bounds)
        assert verdict == feasible, (trial, start, goal, obstacles.tolist(), inflation)
        inflated = np.c_[obstacles[:, :2], radii]
        if _free(start, inflated) and _free(goal, inflated):
            tested += 1
            separated += not feasible
    assert tested > 1200 and separated > 100


def test_connectivity_test_sees_rings_pockets_barriers_and_corners():
    from mca_gym.connectivity import connected

    bounds = (0, 0, 10, 10)

    def check(start, goal, obstacles, expected):
        assert shortest_path(start, goal, obstacles, 0.0, bounds).feasible is expected
        assert connected(np.array(start), np.array(goal), obstacles[:, :2], obstacles[:, 2], bounds) is expected

    ring = _ring((5.0, 5.0), 1.5, 10, 0.6)  # closed: its neighbours overlap
    check((5.0, 5.0), (9.0, 9.0), ring, False)
    check((0.5, 0.5), (9.0, 9.0), ring, True)
    check((3.05, 3.05), (9.0, 9.0), ring, True)  # inside the ring's bounding box, outside the ring
    pocket = _ring((0.5, 5.0), 1.6, 12, 0.6)  # crosses the left wall only: a pocket against it
    check((0.4, 5.0), (9.0, 9.0), pocket, False)
    check((9.0, 1.0), (9.0, 9.0), pocket, True)
    barrier = np.c_[np.linspace(0.0, 10.0, 12), np.full(12, 5.0), np.full(12, 0.6)]  # left wall to right wall
    check((5.0, 1.0), (5.0, 9.0), barrier, False)
    check((5.0, 1.0), (8.0, 2.0), barrier, True)
    # crosses the left and bottom walls but leaves the corner (0, 0) outside: a pocket is cut off
    check((0.1, 0.1), (5.0, 5.0), np.array([[1.0, 1.0, 1.2]]), False)
    check((9.0, 0.5), (5.0, 5.0), np.array([[1.0, 1.0, 1.2]]), True)
    # covering the corner: no pocket; a centre outside the arena meets the outside where it lies
    check((3.0, 0.3), (5.0, 5.0), np.array([[0.5, 0.5, 1.2], [-0.5, 5.0, 1.0]]), True)


def test_connectivity_test_defers_discs_as_wide_as_the_arena():
    from mca_gym.connectivity import connected

    wide = np.array([[5.0, 5.0, 5.0]])
    assert connected(np.array((0.1, 0.1)), np.array((9.9, 9.9)), wide[:, :2], wide[:, 2], (0, 0, 10, 10)) is None


def test_disjoint_sets_two_colour_and_see_odd_cycles():
    from mca_gym.disjoint_sets import relate

    parent, parity = np.arange(4), np.zeros(4, dtype=bool)
    assert relate(parent, parity, 0, 1, True) and relate(parent, parity, 1, 2, True)
    assert relate(parent, parity, 0, 2, False)  # 0 and 2 share a colour: consistent
    assert not relate(parent, parity, 2, 0, True)  # an odd cycle
    assert relate(parent, parity, 3, 0, True) and not relate(parent, parity, 3, 2, False)


def test_disjoint_sets_merge_and_see_cycles():
    from mca_gym.disjoint_sets import join, root

    parent = np.arange(4)
    assert join(parent, 0, 1) and join(parent, 1, 2)
    assert not join(parent, 2, 0)  # closes the cycle 0-1-2
    assert root(parent, 0) == root(parent, 2) != root(parent, 3)


def test_search_queue_pops_distance_node_pairs_in_lexicographic_order():
    """Dijkstra's queue: (distance, node) pairs leave in sorted order, ties broken by node, as heapq's tuples."""
    from mca_gym.planning.tangent_graph import pop, push

    rng = np.random.default_rng(4)
    pairs = {(float(rng.integers(0, 6)) / 4.0, int(node)) for node in rng.permutation(60)}  # many equal distances
    keys, nodes = np.empty(len(pairs)), np.empty(len(pairs), dtype=np.int64)
    size = 0
    for key, node in pairs:
        size = push(keys, nodes, size, key, node)
    popped = []
    while size:
        popped.append((float(keys[0]), int(nodes[0])))
        size = pop(keys, nodes, size)
    assert popped == sorted(pairs)


def test_polyline_samples_arcs_as_numpy_linspace():
    """The compiled sampler gives the bits of ``a0 + np.linspace(0, span, n)[1:]`` (spans of any sign, and 0)."""
    from mca_gym.planning.tangent_graph import polyline

    centres, radii = np.array([[1.0, 2.0], [-3.0, 0.5]]), np.array([0.7, 1.3])
    points = np.array([[0.0, 0.0], [5.0, 5.0]])
    circle, angle = np.array([0, -1, 1, 1]), np.array([0.3, 0.0, 5.9, 2.0])
    span, target = np.array([1.234, 0.0, -2.5, 0.0]), np.array([-1, 1, -1, -1])
    expected = [points[0]]
    for i, a0, delta, node in zip(circle, angle, span, target, strict=True):
        if i < 0:
            expected.append(points[node])
            continue
        n = max(2, int(math.ceil(abs(delta) * radii[i] / 0.05)) + 1)
        ang = a0 + np.linspace(0.0, delta, n)[1:]
        expected.extend(centres[i] + radii[i] * np.stack([np.cos(ang), np.sin(ang)], axis=1))
    np.testing.assert_array_equal(polyline(points, centres, radii, circle, angle, span, target, 0.05), expected)


def test_circle_nodes_order_each_circle_by_angle_and_leave_ties_to_numpy():
    """Groups of distinct angles come sorted; a group with a shared angle is reported and left in node order."""
    from mca_gym.planning.tangent_graph import build_segments, circle_nodes

    rng = np.random.default_rng(7)
    centres, radii = rng.uniform(0.0, 8.0, (6, 2)), rng.uniform(0.2, 0.8, 6)
    points, circle_of, *_ = build_segments(
        np.array([-1.0, -1.0]), np.array([9.0, 9.0]), centres, radii, False, (0.0,) * 4
    )
    on, circle, angles, tied = circle_nodes(points, circle_of, centres)
    assert len(tied) == 0 and len(on) == np.count_nonzero(circle_of >= 0)
    assert np.all(np.diff(circle) >= 0) and np.all(circle_of[on] == circle)
    assert all(np.all(np.diff(angles[circle == c]) > 0) for c in range(6))
    # three equal circles in a row: the outer tangents of (0, 1) and (0, 2) touch circle 0 at one point
    centres, radii = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]]), np.full(3, 0.5)
    points, circle_of, *_ = build_segments(
        np.array([-2.0, 0.1]), np.array([6.0, 0.1]), centres, radii, False, (0.0,) * 4
    )
    on, circle, angles, tied = circle_nodes(points, circle_of, centres)
    assert len(tied) > 0
    for lo, hi in tied.tolist():
        assert np.all(np.diff(on[lo:hi]) > 0)  # node order, for NumPy's sort
        assert len(np.unique(angles[lo:hi])) < hi - lo


_coordinate = st.floats(0.0, 10.0, allow_nan=False)
_circles = st.lists(st.tuples(_coordinate, _coordinate, st.floats(0.1, 1.5)), max_size=10)


@settings(max_examples=80, deadline=None)
@given(
    circles=_circles,
    start=st.tuples(_coordinate, _coordinate),
    goal=st.tuples(_coordinate, _coordinate),
    clearance=st.floats(0.0, 0.3),
    bounded=st.booleans(),
)
def test_the_optimum_is_free_symmetric_and_never_lengthened_by_removing_a_circle(
    circles, start, goal, clearance, bounded
):
    """Invariants of an exact shortest path, whatever the map: checked on the path, not against another solver."""
    obstacles = np.array(circles, dtype=float).reshape(-1, 3)
    bounds = (0.0, 0.0, 10.0, 10.0) if bounded else None
    path = shortest_path(start, goal, obstacles, clearance, bounds)
    back = shortest_path(goal, start, obstacles, clearance, bounds)
    assert path.feasible == back.feasible
    if not path.feasible:
        return
    straight = math.dist(start, goal)
    assert path.length >= straight - 1e-9
    assert back.length == pytest.approx(path.length, rel=1e-9, abs=1e-9)
    pts = path.points
    np.testing.assert_allclose(pts[0], start, atol=1e-12)
    np.testing.assert_allclose(pts[-1], goal, atol=1e-9)
    if len(obstacles):  # every vertex (segment ends, arc samples) keeps the clearance
        gaps = np.hypot(pts[:, None, 0] - obstacles[None, :, 0], pts[:, None, 1] - obstacles[None, :, 1])
        assert np.all(gaps >= obstacles[None, :, 2] + clearance - 1e-6)
    chords = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))  # arcs sampled by chords: a little shorter
    assert path.length * (1.0 - 1e-3) - 1e-9 <= chords <= path.length + 1e-9
    if len(obstacles):
        fewer = shortest_path(start, goal, obstacles[:-1], clearance, bounds)
        assert fewer.feasible and fewer.length <= path.length + 1e-9
