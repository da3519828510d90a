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
