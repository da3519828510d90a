import math

import gymnasium as gym
import numpy as np
import pytest

import mca_gym
from mca_gym import NAMED_SCENARIOS, Scenario, load_scenarios, make_env_config, sample_scenario, save_scenarios
from mca_gym.config import GeneratorConfig
from mca_gym.planning.shortest_path import segment_clearance, shortest_path
from mca_gym.randomization import draw_scenario

DEFAULT = GeneratorConfig()
DENSE = make_env_config(density="dense").generator


def _segment_blocked(s: Scenario) -> bool:
    obs = s.obstacle_array
    gap = segment_clearance(np.array([s.start[:2]]), np.array([s.goal]), obs[:, :2], obs[:, 2] + s.robot_radius)
    return bool((gap < 0).any())


@pytest.mark.parametrize("cfg", [DEFAULT, DENSE], ids=["default", "dense"])
def test_generator_guarantees(cfg):
    for seed in range(100):
        s = sample_scenario(np.random.default_rng(seed), cfg)
        obs = s.obstacle_array
        assert cfg.n_obstacles[0] <= len(obs) <= cfg.n_obstacles[1]
        assert np.all((obs[:, 2] >= cfg.radius[0]) & (obs[:, 2] <= cfg.radius[1]))
        assert math.dist(s.start[:2], s.goal) >= cfg.min_start_goal_distance
        assert s.bounds == cfg.bounds and s.robot_radius == cfg.robot_radius
        for p in (s.start[:2], s.goal):
            assert cfg.edge_margin <= p[0] <= 10 - cfg.edge_margin and cfg.edge_margin <= p[1] <= 10 - cfg.edge_margin
            surface = np.hypot(obs[:, 0] - p[0], obs[:, 1] - p[1]) - obs[:, 2]
            assert surface.min() >= cfg.robot_radius + cfg.start_goal_clearance
        assert _segment_blocked(s), f"seed {seed}: nothing obstructs the straight line"
        path = shortest_path(s.start[:2], s.goal, obs, cfg.robot_radius + cfg.path_clearance, s.bounds)
        assert path.feasible, f"seed {seed}: no path with the promised clearance"


TIGHT = GeneratorConfig(start_goal_clearance=0.0, edge_margin=0.0, cluster_probability=0.9, n_obstacles=(6, 12))


@pytest.mark.parametrize("kind", ["default", "dense", "broad", "tight"])
def test_generated_scenarios_pass_the_public_constructor(kind):
    """Generated maps skip ``_validate`` (valid by construction): the public constructor agrees, field by field."""
    rng = np.random.default_rng(11)
    for _ in range(500):
        if kind == "broad":
            s = draw_scenario(rng, make_env_config(randomization=BROAD))
        else:
            s = sample_scenario(rng, {"default": DEFAULT, "dense": DENSE, "tight": TIGHT}[kind])
        checked = Scenario.from_dict(s.to_dict())
        assert checked == s
        assert all(type(v) is float for v in (*s.start, *s.goal, s.robot_radius, *s.bounds))
        assert all(type(o) is tuple and all(type(v) is float for v in o) for o in s.obstacles)


def test_generator_refuses_coordinates_beyond_the_scenario_limit():
    with pytest.raises(ValueError, match="from the origin"):
        GeneratorConfig(bounds=(0.0, 0.0, 9e5, 9e5), radius=(1e4, 1e4), n_obstacles=(3, 8))


def test_dense_variant_has_clusters():
    clustered = 0
    for seed in range(50):
        obs = sample_scenario(np.random.default_rng(seed), DENSE).obstacle_array
        d = np.hypot(*(obs[:, None, :2] - obs[None, :, :2]).transpose(2, 0, 1))
        gaps = d - (obs[:, None, 2] + obs[None, :, 2])
        np.fill_diagonal(gaps, np.inf)
        clustered += bool((gaps <= 0).any())  # some obstacles touch or overlap
    assert clustered >= 40


def test_json_round_trip(tmp_path):
    scenarios = [sample_scenario(np.random.default_rng(k)) for k in range(3)] + list(NAMED_SCENARIOS.values())
    path = save_scenarios(tmp_path / "suite.json", scenarios)
    assert load_scenarios(path) == scenarios
    assert [Scenario.from_dict(s.to_dict()) for s in scenarios] == scenarios


def test_load_accepts_names(tmp_path):
    f = tmp_path / "named.json"
    f.write_text('["glc-five-obstacles", {"obstacles": [], "start": [1, 1, 0], "goal": [8, 8]}]')
    loaded = load_scenarios(f)
    assert loaded[0] is NAMED_SCENARIOS["glc-five-obstacles"] and loaded[1].goal == (8.0, 8.0)


@pytest.mark.parametrize("name", sorted(NAMED_SCENARIOS))
def test_named_scenarios_are_obstructed_and_feasible(name):
    s = NAMED_SCENARIOS[name]
    assert s.name == name
    assert _segment_blocked(s)
    assert math.isfinite(s.shortest_path_length())


def test_report_geometry():
    s = NAMED_SCENARIOS["report-one-obstacle"]
    assert s.robot_radius == 0.8 and s.obstacles == ((12.0, 20.0, 0.8),)
    assert s.start == pytest.approx((5.0, 20.0, math.pi / 4)) and s.goal == (15.0, 22.0)
    assert len(NAMED_SCENARIOS["glc-five-obstacles"].obstacles) == 5


def test_generator_gives_up_with_clear_error():
    impossible = GeneratorConfig(n_obstacles=(8, 8), radius=(3.0, 3.0), max_tries=20)
    with pytest.raises(RuntimeError, match="no feasible scenario"):
        sample_scenario(np.random.default_rng(0), impossible)


# -- per-episode randomisation of the generator ----------------------------------------------------

BROAD = {
    "dense_probability": 0.5,
    "robot_radius": [0.1, 0.35],
    "radius_factor": [0.7, 1.3],
    "arena": [8.0, 12.0],
    "start_goal_distance": [4.0, 7.0],
}


def test_randomization_off_draws_nothing_and_keeps_the_generator():
    from mca_gym.randomization import episode_generator

    config = mca_gym.EnvConfig()
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    assert episode_generator(rng, config) is config.generator and rng.bit_generator.state == before


def test_randomized_episodes_cover_the_ranges_and_repeat_with_the_seed():
    env = gym.make("MCA-LimitCycle-v0", config={"randomization": BROAD})
    scenarios = []
    for seed in range(60):
        env.reset(seed=seed)
        scenarios.append(env.unwrapped.scenario)
    radii = [s.robot_radius for s in scenarios]
    sides = [s.bounds[2] - s.bounds[0] for s in scenarios]
    counts = [len(s.obstacles) for s in scenarios]
    assert 0.1 <= min(radii) < 0.15 and 0.3 < max(radii) <= 0.35
    assert 8.0 <= min(sides) < 9.0 and 11.0 < max(sides) <= 12.0
    assert max(counts) > 8 and min(counts) < 8  # dense and default episodes both occur
    env.reset(seed=7)
    again = env.unwrapped.scenario
    assert again == scenarios[7]


def test_randomized_vector_env_runs_the_same_episodes_as_gym_make():
    config = {"randomization": BROAD}
    envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=4, config=config)
    envs.reset(seed=20)
    single = gym.make("MCA-LimitCycle-v0", config=config)
    for i in range(4):
        single.reset(seed=20 + i)
        assert envs.unwrapped.scenarios[i] == single.unwrapped.scenario


@pytest.mark.parametrize(
    "randomization, match",
    [
        ({"arena": [12.0, 8.0]}, "lo <= hi"),
        ({"robot_radius": [0.0, 0.3]}, "positive radii"),
        ({"robot_radius": [0.1, 3.0]}, "radius_scale"),
        ({"arena": [5.0, 10.0]}, "corner"),
        ({"dense_probability": 1.5}, "dense_probability"),
    ],
)
def test_randomization_that_could_not_work_is_refused_at_make(randomization, match):
    with pytest.raises(ValueError, match=match):
        gym.make("MCA-LimitCycle-v0", config={"randomization": randomization})
