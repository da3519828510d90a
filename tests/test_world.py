import math

import gymnasium as gym
import numpy as np
import pytest

from mca_gym import Scenario
from mca_gym.world import World


def _env(**config):
    return gym.make("MCA-LimitCycle-v0", config=config)


def test_swept_collision_catches_thin_obstacle_with_long_dt():
    thin = {"obstacles": [[5.0, 5.0, 0.025]], "start": [3.0, 5.0, 0.0], "goal": [9.0, 5.0], "robot_radius": 0.05}
    env = _env(dt=8.0, substeps=1)
    env.reset(options={"scenario": thin})
    _, reward, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
    x, y, _ = env.unwrapped.pose
    # Without the sweep the robot would land at x = 7 m, clear of the obstacle:
    assert math.hypot(7.0 - 5.0, 0.0) > 0.025 + 0.05
    assert info["collision"] and terminated and not info["is_success"]
    assert x == pytest.approx(5.0 - 0.025 - 0.05, abs=1e-6) and y == pytest.approx(5.0)
    assert info["reward_terms"]["collision"] == -10.0
    assert info["path_length"] == pytest.approx(x - 3.0, abs=1e-6)


def test_contact_is_detected_at_normal_speed():
    env = _env()
    env.reset(options={"scenario": {"obstacles": [[5.0, 5.0, 0.5]], "start": [3.0, 5.0, 0.0], "goal": [9.0, 5.0]}})
    for _ in range(200):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert info["collision"]
    assert env.unwrapped.pose[0] == pytest.approx(5.0 - 0.5 - 0.2, abs=1e-6)
    assert info["min_clearance"] == pytest.approx(0.0, abs=1e-6)


def test_leaving_the_arena_is_a_failure():
    env = _env()
    env.reset(options={"scenario": {"obstacles": [], "start": [0.5, 5.0, math.pi], "goal": [9.0, 5.0]}})
    for _ in range(100):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and info["out_of_bounds"] and not info["is_success"] and not info["collision"]
    assert info["reward_terms"]["collision"] == -10.0
    assert env.unwrapped.pose[0] < 0.0


def test_reaching_the_goal():
    env = _env()
    env.reset(options={"scenario": {"obstacles": [], "start": [1.0, 5.0, 0.0], "goal": [3.0, 5.0]}})
    total, steps = 0.0, 0
    while steps < 100:
        _, reward, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        total, steps = total + reward, steps + 1
        if terminated:
            break
    assert info["is_success"] and info["distance_to_goal"] <= 0.2
    assert info["reward_terms"]["goal"] == 10.0
    # progress terms telescope to the distance gained
    assert total == pytest.approx((2.0 - info["distance_to_goal"]) + 10.0 - 0.01 * steps)
    assert info["path_length"] == pytest.approx(2.0 - info["distance_to_goal"], abs=1e-9)  # straight line


def test_pymunk_integrates_the_exact_unicycle_arc():
    world = World(Scenario(obstacles=(), start=(2.0, 2.0, 0.0), goal=(9.0, 9.0)))
    v, w = 0.5, 1.0
    for _ in range(30):
        world.step(v, w, 0.1, 2)
    x, y, theta = world.pose
    assert theta == pytest.approx(3.0)
    # centre of the circle is (2, 2 + v/w)
    assert math.hypot(x - 2.0, y - 2.5) == pytest.approx(v / w, abs=1e-9)
    assert (x, y) == pytest.approx((2.0 + 0.5 * math.sin(3.0), 2.5 - 0.5 * math.cos(3.0)), abs=1e-9)


def test_acceleration_limits_apply():
    env = _env()
    env.reset(options={"scenario": {"obstacles": [], "start": [1.0, 5.0, 0.0], "goal": [9.0, 5.0]}})
    obs, *_ = env.step(np.array([1.0, 1.0], dtype=np.float32))
    layout = env.unwrapped.layout
    decoded = layout.decode(obs)
    assert decoded["v"] == pytest.approx(0.1, abs=1e-6)  # a_max 1 m/s^2 x 0.1 s
    assert decoded["w"] == pytest.approx(0.4, abs=1e-6)  # alpha_max 4 rad/s^2 x 0.1 s
