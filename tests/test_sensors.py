import math

import gymnasium as gym
import numpy as np
import pytest

from mca_gym import Scenario, make_env_config, observation_layout, sample_scenario
from mca_gym.config import RobotConfig, SensorConfig
from mca_gym.sensors import Sensors


def _first_hit(p, direction, obstacles, bounds, max_range):
    """Independent ray cast: march in 1 cm steps, then bisect the first boundary crossing."""

    def blocked(t):
        q = p + t * direction
        x0, y0, x1, y1 = bounds
        inside_obstacle = any(math.hypot(q[0] - ox, q[1] - oy) <= r for ox, oy, r in obstacles)
        return inside_obstacle or not (x0 <= q[0] <= x1 and y0 <= q[1] <= y1)

    t = 0.0
    while t < max_range:
        if blocked(t + 0.01):
            lo, hi = t, t + 0.01
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if blocked(mid) else (mid, hi)
            return hi
        t += 0.01
    return max_range


@pytest.mark.parametrize("seed", range(5))
def test_lidar_matches_independent_ray_cast(seed):
    rng = np.random.default_rng(seed)
    scenario = sample_scenario(rng)
    sensors = Sensors(SensorConfig(), RobotConfig())
    sensors.set_scene(scenario.obstacle_array, scenario.goal, scenario.bounds, scenario.robot_radius)
    x, y, theta = scenario.start
    obs, _, _ = sensors.observe(x, y, theta, 0.0, 0.0)
    ranges = sensors.layout.decode(obs)["lidar"]
    for j, angle in enumerate(sensors.layout.beam_angles):
        direction = np.array([math.cos(theta + angle), math.sin(theta + angle)])
        expected = _first_hit(np.array([x, y]), direction, scenario.obstacles, scenario.bounds, 5.0)
        assert ranges[j] == pytest.approx(expected, abs=1e-5), f"beam {j}"


def test_obstacle_slots_sorted_masked_and_padded():
    scenario = Scenario(
        obstacles=((3.0, 5.0, 0.5), (8.0, 5.0, 1.0), (5.0, 7.0, 0.3), (9.5, 9.5, 0.2)),
        start=(5.0, 5.0, math.pi / 2),
        goal=(1.0, 1.0),
    )
    sensors = Sensors(SensorConfig(n_obstacles=5, lidar_range=5.0), RobotConfig())
    sensors.set_scene(scenario.obstacle_array, scenario.goal, scenario.bounds, scenario.robot_radius)
    obs, nearest, goal_distance = sensors.observe(5.0, 5.0, math.pi / 2, 0.0, 0.0)
    d = sensors.layout.decode(obs)
    # surface distances: 1.5, 2.0, 1.7, ~5.86 (beyond 5 m: not reported)
    assert nearest == pytest.approx(1.5)
    assert goal_distance == pytest.approx(math.hypot(4.0, 4.0))
    assert d["obstacle_mask"].tolist() == [True, True, True, False, False]
    # robot faces +y: world (3, 5) is 2 m to the left -> robot frame (0, 2)
    np.testing.assert_allclose(d["obstacles"][:3], [[0.0, 2.0, 0.5], [2.0, 0.0, 0.3], [0.0, -3.0, 1.0]], atol=1e-5)
    assert np.all(obs[6 + 4 * 3 : 6 + 4 * 5] == 0.0)
    # goal (1, 1) seen from (5, 5) facing +y: behind-left
    np.testing.assert_allclose(d["goal"], [-4.0, 4.0], atol=1e-5)


def test_obstacle_range_fills_slots_beyond_the_lidar_and_leaves_the_lidar_alone():
    scenario = Scenario(
        obstacles=((3.0, 5.0, 0.5), (8.0, 5.0, 1.0), (5.0, 7.0, 0.3), (9.5, 9.5, 0.2)),
        start=(5.0, 5.0, math.pi / 2),
        goal=(1.0, 1.0),
    )
    near, far = (Sensors(SensorConfig(n_obstacles=5, obstacle_range=r), RobotConfig()) for r in (None, 8.0))
    assert (near.cfg.slot_range, far.cfg.slot_range, far.cfg.position_scale) == (5.0, 8.0, 10.0)
    obs = []
    for sensors in (near, far):
        sensors.set_scene(scenario.obstacle_array, scenario.goal, scenario.bounds, scenario.robot_radius)
        obs.append(sensors.observe(5.0, 5.0, math.pi / 2, 0.0, 0.0)[0])
    d_near, d_far = near.layout.decode(obs[0]), far.layout.decode(obs[1])
    assert d_near["obstacle_mask"].sum() == 3 and d_far["obstacle_mask"].tolist() == [True] * 4 + [False]
    # the fourth, 5.86 m away: world (9.5, 9.5) from (5, 5) facing +y -> robot frame (4.5, -4.5)
    np.testing.assert_allclose(d_far["obstacles"], [*d_near["obstacles"][:3], [4.5, -4.5, 0.2], [0, 0, 0]], atol=1e-5)
    np.testing.assert_array_equal(d_far["lidar"], d_near["lidar"])
    np.testing.assert_array_equal(obs[1][near.layout.slices["lidar"]], obs[0][near.layout.slices["lidar"]])
    with pytest.raises(ValueError, match="obstacle_range"):
        SensorConfig(obstacle_range=0.0)


def test_gap_entries_give_each_slots_surface_gap_to_its_nearest_neighbour():
    # from (0, 0) facing +x: A (2.5 m to its surface), B 0.5 m beyond A, C overlapping B, D 8 m off
    obstacles = np.array([[3.0, 0.0, 0.5], [4.5, 0.0, 0.5], [4.5, 1.2, 0.8], [0.0, 8.5, 0.5]])
    plain, gaps = (Sensors(SensorConfig(gap_range=g), RobotConfig()) for g in (None, 2.0))
    obs = []
    for sensors in (plain, gaps):
        sensors.set_scene(obstacles, (9.0, 9.0), (-1.0, -1.0, 10.0, 10.0), 0.2)
        obs.append(sensors.observe(0.0, 0.0, 0.0, 0.0, 0.0)[0])
    layout = gaps.layout
    assert layout.size == plain.layout.size + 5 and "obstacle_gaps" not in plain.layout.slices
    np.testing.assert_array_equal(obs[1][: plain.layout.size], obs[0])  # the gaps only follow the lidar
    d = layout.decode(obs[1])
    # slots by surface distance: A 2.5, B 4.0, C 3.84 -> A, C, B; D lies beyond the 5 m slot range
    np.testing.assert_allclose(d["obstacles"][:3, 2], [0.5, 0.8, 0.5], atol=1e-6)
    # A-B 1.5 - 1.0 = 0.5 (A-C: 1.92 - 1.3 = 0.62); B-C overlap: 1.2 - 1.3 = -0.1; empty slots 0
    np.testing.assert_allclose(d["obstacle_gaps"], [0.5, -0.1, -0.1, 0.0, 0.0], atol=1e-6)
    lone = Sensors(SensorConfig(gap_range=0.25), RobotConfig())
    lone.set_scene(obstacles[[0, 3]], (9.0, 9.0), (-1.0, -1.0, 10.0, 10.0), 0.2)
    assert lone.layout.decode(lone.observe(0.0, 0.0, 0.0, 0.0, 0.0)[0])["obstacle_gaps"][0] == 0.25  # none in range
    with pytest.raises(ValueError, match="gap_range"):
        SensorConfig(gap_range=-1.0)


def test_speeds_are_the_decoded_speeds_and_refuse_a_wrong_size():
    env = gym.make("MCA-LimitCycle-v0")
    obs, _ = env.reset(seed=3)
    batch = np.stack([env.step(np.array([0.8, -0.4], dtype=np.float32))[0] for _ in range(4)])
    layout = observation_layout(env)
    for o in (obs, batch):
        speeds, decoded = layout.speeds(o), layout.decode(o)
        assert set(speeds) == {"v", "w"}
        np.testing.assert_array_equal(speeds["v"], decoded["v"])
        np.testing.assert_array_equal(speeds["w"], decoded["w"])
    assert batch[-1, 3] > 0 and layout.speeds(batch)["v"][-1] > 0
    with pytest.raises(ValueError, match="entries"):
        layout.speeds(obs[:-1])


def test_observations_stay_in_bounds_over_random_rollouts():
    env = gym.make("MCA-LimitCycle-Dense-v0")
    layout = observation_layout(env)
    assert layout.size == env.observation_space.shape[0] == 58
    obs, _ = env.reset(seed=0)
    for _ in range(3000):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert obs.dtype == np.float32 and np.all(np.isfinite(obs)) and np.all(np.abs(obs) <= 1.0)
        if terminated or truncated:
            obs, _ = env.reset()


def test_custom_sensor_sizes():
    env = gym.make("MCA-LimitCycle-v0", config={"sensor": {"n_obstacles": 2, "n_beams": 8}})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6 + 8 + 8,)
    assert set(observation_layout(env).slices) == {
        "goal_distance",
        "goal_bearing",
        "v",
        "w",
        "robot_radius",
        "obstacles",
        "lidar",
    }


def test_density_kwarg_and_config_agree():
    assert make_env_config(density="dense").generator.n_obstacles == (8, 12)
    env = gym.make("MCA-LimitCycle-Dense-v0")
    env.reset(seed=0)
    assert 8 <= len(env.unwrapped.scenario.obstacles) <= 12


def _every_beam(x, y, theta, obstacles, bounds, lidar_range, beam_directions):
    """Lidar ranges [m] with every beam tested against every circle (the nearer root of |t d - p| = r, ahead)."""
    c, s = math.cos(theta), math.sin(theta)
    ranges = []
    for bc, bs in beam_directions.tolist():
        dx, dy = c * bc - s * bs, s * bc + c * bs  # the beam in the world frame
        ix, iy = 1.0 / (dx + 1e-300), 1.0 / (dy + 1e-300)
        x0, y0, x1, y1 = bounds
        best = min(max((x0 - x) * ix, (x1 - x) * ix), max((y0 - y) * iy, (y1 - y) * iy))
        for ox, oy, r in obstacles:
            rx, ry = ox - x, oy - y
            off = rx * rx + ry * ry - r * r
            along = rx * dx + ry * dy
            if along >= math.sqrt(max(off, 0.0)):
                best = min(best, along - math.sqrt(max(along * along - off, 0.0)))
        ranges.append(min(max(best, 0.0), lidar_range))
    return np.array(ranges)


def test_lidar_tests_only_the_beams_that_can_hit_and_misses_none():
    """The kernel computes, per circle, only the beams within its angular half-width: the same ranges as every beam.

    Adversarial poses: beams tangent to a circle, the robot inside a circle, headings on beam
    angles and far from zero.
    """
    cfg = SensorConfig()
    sensors = Sensors(cfg, RobotConfig())
    spacing = 2.0 * math.pi / cfg.n_beams
    rng = np.random.default_rng(11)
    for _ in range(1500):
        x, y = rng.uniform(0.5, 9.5, 2)
        theta = [rng.uniform(-7, 7), int(rng.integers(-40, 40)) * spacing, rng.uniform(-1e4, 1e4)][rng.integers(3)]
        obstacles = []
        for _ in range(rng.integers(0, 9)):
            kind = rng.integers(3)
            if kind == 0:  # tangent to beam k (up to rounding)
                d, k, off = rng.uniform(0.3, 6.0), rng.integers(cfg.n_beams), rng.uniform(0.05, 0.6)
                angle = theta + k * spacing + off
                obstacles.append((x + d * math.cos(angle), y + d * math.sin(angle), d * math.sin(off)))
            elif kind == 1:  # around the robot
                obstacles.append((x + rng.uniform(-0.3, 0.3), y + rng.uniform(-0.3, 0.3), rng.uniform(0.4, 1.0)))
            else:
                obstacles.append((*rng.uniform(-1.0, 11.0, 2), rng.uniform(0.05, 1.5)))
        sensors.set_scene(np.array(obstacles).reshape(-1, 3), (5.0, 5.0), (0.0, 0.0, 10.0, 10.0), 0.2)
        obs, _, _ = sensors.observe(x, y, theta, 0.0, 0.0)
        bounds = (0.0, 0.0, 10.0, 10.0)
        expected = _every_beam(x, y, theta, obstacles, bounds, cfg.lidar_range, sensors.layout.beam_directions)
        lidar = obs[sensors.layout.slices["lidar"]]
        assert np.array_equal(lidar, (expected * (1.0 / cfg.lidar_range)).astype(np.float32))
