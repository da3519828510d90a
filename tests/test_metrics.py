import math

import gymnasium as gym
import numpy as np
import pytest

from mca_gym.controllers import Mode
from mca_gym.metrics import ControllerTracker, EpisodeTracker


def test_switches_count_changes_of_mode_only():
    t = ControllerTracker()
    for mode in [0, 0, 1, 1, 0, 2, 2, 0]:
        t.step(mode, avoided=7 if mode else -1)
    assert t.switches == 4
    assert t.avoided == {7}


def test_unknown_mode_never_switches():
    t = ControllerTracker()
    for _ in range(5):
        t.step(Mode.UNKNOWN)
    assert t.switches == 0


def test_controller_counts_reach_the_episode_metrics():
    t, c = EpisodeTracker(dt=0.1, w_max=2.0, robot_radius=0.2), ControllerTracker()
    for mode, avoided in [(0, -1), (1, 3), (1, 3), (0, -1), (2, 5), (0, -1)]:
        t.step(0.05, 0.0)
        c.step(mode, avoided)
    m = t.metrics(controller=c)
    assert (m.switches, m.obstacles_avoided, m.switches_per_obstacle) == (4, 2, 2.0)
    assert t.metrics().switches == 0  # a policy without modes


def test_steering_reversals_ignore_small_w():
    t = EpisodeTracker(dt=0.1, w_max=2.0, robot_radius=0.2)
    for w in [0.5, 0.1, -0.1, 0.6, -0.5, -0.19, 0.3, 0.0, 0.25]:
        t.step(0.05, w)
    # significant (|w| > 0.2): +0.5, +0.6, -0.5, +0.3, +0.25 -> two sign changes
    assert t.steering_reversals == 2


def test_metrics_of_a_successful_episode():
    t = EpisodeTracker(dt=0.1, w_max=2.0, robot_radius=0.2)
    t.observe_clearance(1.0)
    for _ in range(40):
        t.step(0.05, 0.0)
        t.observe_clearance(0.5)
    t.success = True
    m = t.metrics(optimal_length=1.6)
    assert m.path_length == pytest.approx(2.0) and m.path_ratio == pytest.approx(1.25)
    assert m.time_to_goal == pytest.approx(4.0) and m.min_clearance == pytest.approx(0.3)
    assert not m.timeout and m.switches_per_obstacle == 0.0


def test_failed_episode_has_no_ratio_and_serialises():
    t = EpisodeTracker(dt=0.1, w_max=2.0, robot_radius=0.2)
    t.step(0.05, 0.0)
    m = t.metrics(optimal_length=3.0, truncated=True)
    assert m.timeout and math.isnan(m.path_ratio)
    assert m.to_dict()["path_ratio"] is None and m.to_dict()["time_to_goal"] is None


def test_env_episode_metrics_agree_with_info():
    env = gym.make("MCA-LimitCycle-v0", scenario={"obstacles": [], "start": [1.0, 5.0, 0.0], "goal": [5.0, 5.0]})
    env.reset()
    for _ in range(200):
        *_, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    m = env.unwrapped.episode_metrics()
    assert m.success and m.path_length == info["path_length"]
    assert env.unwrapped.optimal_length == pytest.approx(4.0 - 0.2)  # to the goal region
    assert m.path_ratio == pytest.approx(m.path_length / 3.8)
    assert 1.0 - 1e-9 <= m.path_ratio < 1.02  # straight drive: optimal up to the last step's overshoot
