import math

import gymnasium as gym
import numpy as np
import pytest

from mca_gym import NAMED_SCENARIOS, Scenario, sample_scenario
from mca_gym.config import GeneratorConfig
from mca_gym.controllers.limit_cycle import CLOCKWISE, COUNTER_CLOCKWISE
from mca_gym.planning.glc import GLCConfig, glc_star
from mca_gym.planning.lc_segment import PlanningScene, optimal_segment, segment_score, teaching_mu_search

EIGHT = GeneratorConfig(n_obstacles=(8, 8))


def test_no_obstacle_on_the_line_gives_one_straight_segment():
    s = Scenario(obstacles=((5.0, 8.0, 0.5),), start=(1.0, 2.0, 0.0), goal=(9.0, 2.0))
    plan = glc_star(s)
    assert [w.kind for w in plan.waypoints] == ["straight"]
    assert plan.length == pytest.approx(8.0)


@pytest.mark.parametrize("offset, side", [(0.3, COUNTER_CLOCKWISE), (-0.3, CLOCKWISE)])
def test_one_obstacle_plan_takes_the_shorter_side(offset, side):
    # obstacle slightly above (below) the line: the short way passes below (above) it
    s = Scenario(obstacles=((5.0, 5.0 + offset, 0.8),), start=(1.0, 5.0, 0.0), goal=(9.0, 5.0))
    plan = glc_star(s)
    assert plan.feasible and plan.waypoints[0].kind == "limit-cycle"
    assert plan.waypoints[0].direction == side
    mid = plan.path[np.argmin(np.abs(plan.path[:, 0] - 5.0))]
    assert np.sign(mid[1] - 5.0 - offset) == -np.sign(offset)


@pytest.mark.parametrize("seed", range(12))
def test_paths_are_collision_free_with_the_stated_clearance(seed):
    s = sample_scenario(np.random.default_rng(seed), EIGHT)
    cfg = GLCConfig()
    plan = glc_star(s, cfg)
    if not plan.feasible:
        pytest.skip("no plan on this map")
    dense = np.concatenate(
        [p + np.linspace(0, 1, 20)[:, None] * (q - p) for p, q in zip(plan.path[:-1], plan.path[1:], strict=True)]
    )
    obs = s.obstacle_array
    gap = (
        np.hypot(dense[:, None, 0] - obs[None, :, 0], dense[:, None, 1] - obs[None, :, 1])
        - obs[None, :, 2]
        - s.robot_radius
    )
    # stated clearance: M_s - collision tolerance beyond the robot radius; 1 mm for the sampled arcs
    assert gap.min() >= cfg.safety_margin - cfg.collision_tolerance - 1e-3
    x0, y0, x1, y1 = s.bounds
    assert np.all((dense[:, 0] >= x0) & (dense[:, 0] <= x1) & (dense[:, 1] >= y0) & (dense[:, 1] <= y1))
    np.testing.assert_allclose(plan.path[0], s.start[:2])
    np.testing.assert_allclose(plan.path[-1], s.goal)


def test_shortcuts_never_lengthen_a_plan():
    compared = 0
    for seed in range(30):
        s = sample_scenario(np.random.default_rng(seed), EIGHT)
        with_cuts = glc_star(s, GLCConfig(shortcuts=True))
        without = glc_star(s, GLCConfig(shortcuts=False))
        if without.feasible:
            compared += 1
            assert with_cuts.feasible and with_cuts.cost <= without.cost + 1e-9
    assert compared >= 10


def test_hybrid_mu_search_is_never_worse_than_the_teaching_bisection():
    s = NAMED_SCENARIOS["glc-five-obstacles"]
    scene = PlanningScene(s, GLCConfig())
    better = 0
    configs = [s.start, (1.2, 1.2, 0.3), (0.8, 2.2, -0.4), (2.6, 3.5, -0.5)]
    for config in configs:
        for j in range(len(s.obstacles)):
            for side in (CLOCKWISE, COUNTER_CLOCKWISE):
                _, teaching = teaching_mu_search(scene, config, j, side)
                best, evaluated = optimal_segment(scene, config, j, side)
                hybrid = min((_score(scene, seg) for _, seg in evaluated), default=math.inf)
                # 1 mm: the score varies by micrometres across a flat optimum, far below the
                # 5 cm integration step; a real miss of the optimum is centimetres
                assert hybrid <= teaching + 1e-3, (config, j, side)
                better += hybrid < teaching - 1e-3
    assert better > 0  # the broad interval finds strictly better segments somewhere


def _score(scene, seg):
    return segment_score(scene, seg)


def test_planning_time_on_the_report_map():
    plan = glc_star(NAMED_SCENARIOS["glc-five-obstacles"])
    assert plan.feasible and plan.nodes_expanded >= 1 and plan.planning_time > 0


def test_glc_policy_follows_the_plan_in_the_env():
    from mca_gym.baselines import make_policy

    from mca_gym.evaluation import run_episode

    env = gym.make("MCA-LimitCycle-v0")
    policy = make_policy("glc", env)
    for seed in range(5):
        record = run_episode(env, policy, seed=seed)
        assert record.metrics.success and not record.metrics.collision
        assert set(np.unique(record.modes)) <= {0, 1, 2}


def test_glc_with_the_experts_margin_keeps_the_experts_clearance():
    """``glc-expert-margin`` plans with M_s = 0.2 m, so it keeps farther from obstacles than ``glc`` (0.14 m)."""
    from mca_gym.baselines import make_policy

    from mca_gym.controllers.limit_cycle import LimitCycleConfig
    from mca_gym.evaluation import run_episodes

    envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=8, autoreset_mode="Disabled")
    wide = make_policy("glc-expert-margin", envs)
    assert wide.config.safety_margin == LimitCycleConfig().safety_margin == 0.2
    clearance = {}
    for name in ("glc", "glc-expert-margin"):
        records = run_episodes(envs, make_policy(name, envs), list(range(8)))
        assert all(r.metrics.success for r in records)
        clearance[name] = min(r.metrics.min_clearance for r in records)
    assert clearance["glc-expert-margin"] > clearance["glc"] + 0.03


@pytest.mark.parametrize("s", [CLOCKWISE, COUNTER_CLOCKWISE])
def test_a_segment_steps_along_the_limit_cycle_field_onto_its_orbit(s):
    """Each step moves speed * dt along the field; the run turns in the sense s and settles on R_c."""
    scenario = Scenario(obstacles=((5.0, 5.0, 0.8),), start=(2.0, 5.2, 0.0), goal=(9.0, 5.0))
    scene = PlanningScene(scenario, GLCConfig(shortcuts=False))
    (seg,) = scene.simulate((2.0, 5.2, 0.0), 0, s, np.array([8.0 / float(scene.r_c[0]) ** 2]))
    cfg = scene.cfg
    steps = np.diff(seg.path, axis=0)
    np.testing.assert_allclose(np.hypot(steps[:, 0], steps[:, 1]), cfg.speed * cfg.dt, rtol=1e-12)
    rel = seg.path[:-1] - scene.centres[0]
    cross = rel[:, 0] * steps[:, 1] - rel[:, 1] * steps[:, 0]  # > 0: counter-clockwise about the obstacle
    radius = np.hypot(rel[:, 0], rel[:, 1])
    near = radius < 1.5 * scene.r_c[0]
    assert near.any() and np.all(np.sign(cross[near]) == -s)
    assert abs(radius[-1] - scene.r_c[0]) < 0.05 * scene.r_c[0]
    assert np.all(radius[near] >= scene.unsafe[0]) and not seg.hits


def test_a_segment_into_a_circle_records_the_hit_and_fails():
    # a second obstacle sits on the orbit of the first: the run enters it
    scenario = Scenario(obstacles=((5.0, 5.0, 0.8), (5.0, 6.25, 0.4)), start=(2.0, 5.0, 0.0), goal=(9.0, 5.0))
    scene = PlanningScene(scenario, GLCConfig(shortcuts=False))
    (seg,) = scene.simulate((2.0, 5.0, 0.0), 0, CLOCKWISE, np.array([8.0 / float(scene.r_c[0]) ** 2]))
    assert seg.hits == {1} and not math.isfinite(seg.cost)
    assert len(seg.path) == 1  # an infeasible segment keeps only its start


def test_closed_gaps_puts_a_touching_circle_in_each_narrow_gap_only():
    from mca_gym.planning.gaps import closed_gaps

    scenario = Scenario(
        obstacles=((4.0, 5.0, 0.5), (5.5, 5.0, 0.5), (8.0, 5.0, 0.5), (5.5, 5.6, 0.3)),
        start=(1.0, 1.0, 0.0),
        goal=(9.0, 9.0),
    )
    closed, owners = closed_gaps(scenario, width=1.2, keep=0.39)
    assert closed.obstacles[:4] == scenario.obstacles  # the real indices are unchanged
    # 0-1: gap 0.5, closed at its midpoint; 1-2: gap 1.5, open; 1-3 overlap: nothing to close; 0-3 gap 0.77
    gap_03 = math.hypot(1.5, 0.6) - 0.8
    t = (0.5 + gap_03 / 2) / math.hypot(1.5, 0.6)
    expected = [(4.75, 5.0, 0.25), (4.0 + 1.5 * t, 5.0 + 0.6 * t, gap_03 / 2)]
    np.testing.assert_allclose(closed.obstacles[4:], expected, atol=1e-12)
    assert owners == (0, 0)
    for ox, oy, r in closed.obstacles[4:]:  # each virtual circle touches both surfaces of its pair
        touching = [math.hypot(ox - x, oy - y) - rr - r for x, y, rr in scenario.obstacles]
        assert sorted(abs(d) for d in touching)[1] < 1e-12
    # a gap beside the start stays open: the robot starts in it
    inside = Scenario(obstacles=scenario.obstacles[:2], start=(4.75, 4.5, 0.0), goal=(9.0, 9.0))
    assert closed_gaps(inside, 1.2, 0.39)[0] is inside
    with pytest.raises(ValueError, match="width"):
        closed_gaps(scenario, 0.0, 0.39)


def test_closed_gaps_send_the_plan_round_the_pair():
    """A gap of 0.9 m between two obstacles is open to gLC* (R_R + M_s = 0.4 m each side) but closed at +0.4 m."""
    from mca_gym.planning.gaps import closed_gaps

    scenario = Scenario(obstacles=((5.0, 3.55, 1.0), (5.0, 6.45, 1.0)), start=(1.0, 5.0, 0.0), goal=(9.0, 5.0))
    cfg = GLCConfig(safety_margin=0.2)

    def between(path):  # does the path cross the segment joining the two centres (x = 5, 3.55 < y < 6.45)?
        k = np.flatnonzero(np.diff(np.sign(path[:, 0] - 5.0)))
        return any(3.55 < y < 6.45 for y in path[k, 1])

    open_plan = glc_star(scenario, cfg)
    closed, _ = closed_gaps(scenario, 2 * (0.2 + 0.2) + 0.4, 0.39)
    closed_plan = glc_star(closed, cfg)
    assert open_plan.feasible and closed_plan.feasible
    assert between(open_plan.path) and not between(closed_plan.path)
    assert closed_plan.length > open_plan.length


def test_glc_closed_gaps_drives_its_episodes_and_reports_real_obstacles():
    from mca_gym.baselines import GAP_CLOSING, make_policy
    from mca_gym.baselines.glc import GLCPolicy

    from mca_gym.evaluation import run_episodes

    envs = gym.make_vec("MCA-LimitCycle-Dense-v0", num_envs=8, autoreset_mode="Disabled")
    policy = make_policy("glc-closed-gaps", envs)
    assert policy.gap_closing == GAP_CLOSING == 0.4 and policy.config.safety_margin == 0.2
    records = run_episodes(envs, policy, list(range(16)))
    assert all(r.metrics.success and not r.metrics.collision for r in records)
    state = policy.predict(envs.reset(seed=0)[0])[1]
    n_real = [len(s.obstacles) for s in envs.unwrapped.scenarios]
    assert any(f.owners for f in state.episodes)  # dense maps have narrow gaps
    assert all(len(f.scenario.obstacles) - len(f.owners) == n for f, n in zip(state.episodes, n_real, strict=True))
    assert all(
        f.real_obstacle(j) < n
        for f, n in zip(state.episodes, n_real, strict=True)
        for j in range(len(f.scenario.obstacles))
    )
    with pytest.raises(ValueError, match="gap_closing"):
        GLCPolicy(envs, gap_closing=-0.1)
