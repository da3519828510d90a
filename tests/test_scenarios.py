import dataclasses
import hashlib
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


def _check_guarantees(s: Scenario, cfg: GeneratorConfig, seed: int) -> None:
    """The promises of ``sample_scenario`` but the obstacle count."""
    obs = s.obstacle_array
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


@pytest.mark.parametrize("cfg", [DEFAULT, DENSE], ids=["default", "dense"])
def test_generator_guarantees(cfg):
    for seed in range(100):
        s = sample_scenario(np.random.default_rng(seed), cfg)
        assert cfg.n_obstacles[0] <= len(s.obstacles) <= cfg.n_obstacles[1]
        _check_guarantees(s, cfg, seed)


def _cup(obs: np.ndarray) -> np.ndarray:
    """The leading obstacles of one radius, each overlapping the one before: a trap's discs."""
    m = 1
    while m < len(obs) and obs[m, 2] == obs[0, 2] and math.dist(obs[m, :2], obs[m - 1, :2]) < 2 * obs[0, 2]:
        m += 1
    return obs[:m]


@pytest.mark.parametrize(
    "cfg", [GeneratorConfig(trap_probability=1.0), dataclasses.replace(DENSE, trap_probability=1.0)]
)
def test_traps_are_cups_open_toward_the_start(cfg):
    for seed in range(100):
        s = sample_scenario(np.random.default_rng(seed), cfg)
        _check_guarantees(s, cfg, seed)
        cup = _cup(s.obstacle_array)
        r = cup[0, 2]
        assert 5 <= len(cup) <= 10 and len(s.obstacles) - len(cup) + 1 <= cfg.n_obstacles[1]
        steps = np.hypot(*np.diff(cup[:, :2], axis=0).T)
        assert np.all(steps <= 1.5 * r + 1e-9)  # neighbours overlap: no gap to drive through
        # the centres lie on one circle, of radius 2-3 r, about a point within r/2 of the start-goal segment
        start, goal = np.array(s.start[:2]), np.array(s.goal)
        u = (goal - start) / np.linalg.norm(goal - start)
        centre = np.linalg.lstsq(  # of the circle through the discs' centres
            2 * (cup[1:, :2] - cup[0, :2]), (cup[1:, :2] ** 2).sum(1) - (cup[0, :2] ** 2).sum(), rcond=None
        )[0]
        radii = np.hypot(*(cup[:, :2] - centre).T)
        assert np.allclose(radii, radii[0]) and 2 * r - 1e-9 <= radii[0] <= 3 * r + 1e-9
        along, across = (centre - start) @ u, u[0] * (centre - start)[1] - u[1] * (centre - start)[0]
        assert 0.3 - 1e-9 <= along / math.dist(start, goal) <= 0.7 + 1e-9 and abs(across) <= 0.5 * r + 1e-9
        bottom = cup[:, :2].mean(axis=0) - centre  # the arc is symmetric about the direction to the goal
        assert bottom @ u > 0.99 * np.linalg.norm(bottom)  # its bottom faces the goal, its mouth the start


DEFAULT_MAPS = "6503de30508eabc6e6ddf5181c3097df0c0644a68d219e13dd5d95b5f090531b"
"""SHA-256 of the first 50 default and 50 dense maps from seed 3, rounded to 1e-9 m (before traps existed)."""


def test_default_maps_stay_those_drawn_before_traps_existed_and_traps_need_an_obstruction():
    digest = hashlib.sha256()
    for cfg in (DEFAULT, DENSE):
        rng = np.random.default_rng(3)
        for _ in range(50):
            s = sample_scenario(rng, cfg)
            digest.update(np.round([*np.ravel(s.obstacles), *s.start, *s.goal], 9).tobytes())
    assert digest.hexdigest() == DEFAULT_MAPS  # a zero trap probability draws nothing more
    with pytest.raises(ValueError, match="trap_probability"):
        GeneratorConfig(trap_probability=0.5, obstruct=False)
    with pytest.raises(ValueError, match="trap_probability"):
        GeneratorConfig(trap_probability=1.5)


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
