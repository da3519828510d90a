"""Route distance (``mca_gym.route``) against the exact shortest path, and the route reward term."""

import math

import gymnasium as gym
import numpy as np
import pytest

import mca_gym  # noqa: F401
from mca_gym.policies import ExpertPolicy
from mca_gym.route import SAMPLES, Route
from mca_gym.scenarios import Scenario

BOUND = 1.0 / math.cos(math.pi / SAMPLES)  # the polygons' vertex radius over the circle's


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Dense-v0"])
def test_route_distance_is_the_exact_shortest_path_within_the_polygon_bound(env_id):
    env = gym.make(env_id)
    ratios = []
    for seed in range(60):
        env.reset(seed=seed)
        s = env.unwrapped.scenario
        route = Route(s.obstacle_array, s.robot_radius, s.goal, s.bounds)
        ratios.append(route.distance(*s.start[:2]) / s.shortest_path_length())
    assert min(ratios) >= 1.0 - 1e-12 and max(ratios) <= BOUND
    assert max(ratios) > 1.0  # the generated maps do bend the routes round obstacles


def test_route_distance_is_the_straight_line_where_the_goal_is_in_sight():
    s = Scenario(obstacles=[(5.0, 5.0, 1.0)], start=(1.0, 5.0, 0.0), goal=(9.0, 5.0), robot_radius=0.2)
    route = Route(s.obstacle_array, s.robot_radius, s.goal, s.bounds)
    assert route.distance(1.0, 8.0) == pytest.approx(math.hypot(8.0, 3.0))  # passes above the obstacle
    # behind the obstacle: a tangent to the inflated circle, an arc, a tangent (the exact optimum)
    exact = s.shortest_path_length()
    assert exact < route.distance(1.0, 5.0) <= exact * BOUND
    r, d = 1.2, 4.0  # inflated radius; centre to start and to goal
    tangent, arc = math.sqrt(d * d - r * r), r * (math.pi - 2.0 * math.acos(r / d))
    assert exact == pytest.approx(2.0 * tangent + arc)


def test_an_enclosed_point_gets_the_straight_line():
    ring = [(5.0 + 1.5 * math.cos(a), 5.0 + 1.5 * math.sin(a), 0.5) for a in np.linspace(0, 2 * math.pi, 12, False)]
    route = Route(np.array(ring), 0.2, np.array([9.0, 9.0]), np.array([0.0, 0.0, 10.0, 10.0]))
    assert route.distance(5.0, 5.0) == pytest.approx(math.hypot(4.0, 4.0))  # no node in sight


def test_route_terms_sum_to_the_route_distance_covered():
    config = {"reward": {"progress": 0.0, "route": 1.0}}
    env = gym.make("MCA-LimitCycle-Dense-v0", config=config)
    expert = ExpertPolicy.for_env(env)
    for seed in (1, 2, 3):
        obs, info = env.reset(seed=seed)
        s = env.unwrapped.scenario
        route = Route(s.obstacle_array, s.robot_radius, s.goal, s.bounds)
        state, start, total, done = None, True, 0.0, False
        assert info["reward_terms"]["route"] == 0.0
        while not done:
            action, state = expert.predict(obs[None], state, episode_start=np.array([start]), deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action[0])
            start, done = False, terminated or truncated
            assert info["reward_terms"]["progress"] == 0.0
            total += info["reward_terms"]["route"]
        x, y, _ = env.unwrapped.pose
        assert info["is_success"]
        assert total == pytest.approx(route.distance(*s.start[:2]) - route.distance(x, y), abs=1e-9)
        goal_radius = env.unwrapped.config.goal_radius  # the route from the start, less what is left
        assert s.shortest_path_length() - goal_radius <= total <= s.shortest_path_length() * BOUND
