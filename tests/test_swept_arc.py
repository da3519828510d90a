"""The swept collision test covers the arc the unicycle drives, in the single env and the batched core."""

import math

import gymnasium as gym
import numpy as np
import pytest

import mca_gym  # noqa: F401
from mca_gym.actions import from_command
from mca_gym.batch import swept_arc_contact
from mca_gym.robot import unicycle_step

ROBOT = 0.2
THIN = 0.05
SAMPLES = 20_001
BAND = 2e-6
"""Contacts this close to grazing [m] are not judged: the dense reference itself resolves ~1e-7 m."""


def arc_points(pose, v, w, duration):
    t = np.linspace(0.0, duration, SAMPLES)
    pts = np.array([unicycle_step(pose, v, w, float(s))[:2] for s in t])
    return t, pts


def reference(pose, v, w, duration, obstacle):
    """(min surface gap along the arc [m], first sampled time of contact or None) by dense sampling."""
    t, pts = arc_points(pose, v, w, duration)
    gap = np.hypot(pts[:, 0] - obstacle[0], pts[:, 1] - obstacle[1]) - obstacle[2] - ROBOT
    inside = np.flatnonzero(gap <= 0.0)
    return gap.min(), (t[inside[0]] if len(inside) else None)


def grazing_case(rng):
    """A random arc and a thin obstacle whose surface passes within a few mm of the swept disc (clear of the start)."""
    while True:
        case = _grazing_case(rng)
        pose, obstacle = case[0], case[-1]
        if math.hypot(pose[0] - obstacle[0], pose[1] - obstacle[1]) - THIN - ROBOT > 0.01:
            return case


def _grazing_case(rng):
    pose = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-math.pi, math.pi)))
    v = float(rng.uniform(0.05, 0.5))
    w = float(rng.choice([-1, 1]) * rng.uniform(0.05, 2.0))
    duration = float(rng.uniform(0.1, 4.0))
    t = float(rng.uniform(0.1, 0.9)) * duration
    x, y, theta = unicycle_step(pose, v, w, t)
    side = rng.choice([-1.0, 1.0])  # obstacle inside or outside the turn
    normal = np.array([-math.sin(theta), math.cos(theta)]) * side
    gap = float(rng.uniform(-0.01, 0.01))
    centre = np.array([x, y]) + normal * (ROBOT + THIN + gap)
    return pose, v, w, duration, (float(centre[0]), float(centre[1]), THIN)


def test_arc_kernel_matches_dense_sampling_near_grazing():
    rng = np.random.default_rng(0)
    judged = contacts = 0
    for _ in range(400):
        pose, v, w, duration, obstacle = grazing_case(rng)
        alpha = swept_arc_contact(
            np.array([pose[0]]), np.array([pose[1]]), np.array([pose[2]]), np.array([v]), np.array([w]), duration,
            np.array([[obstacle[:2]]]), np.array([[obstacle[2]]]), np.array([ROBOT]), np.ones((1, 1), bool),
        )[0]  # fmt: skip
        gap, first = reference(pose, v, w, duration, obstacle)
        if abs(gap) < BAND:
            continue
        judged += 1
        if gap < 0:  # the arc touches: found, at the first sampled contact within one sample
            contacts += 1
            assert alpha < 1.0
            assert abs(alpha * duration - first) <= duration / (SAMPLES - 1) + 1e-9
            x, y, _ = unicycle_step(pose, v, w, alpha * duration)
            assert math.hypot(x - obstacle[0], y - obstacle[1]) == pytest.approx(ROBOT + THIN, abs=1e-7)
        else:  # the arc misses: no false contact
            assert alpha == math.inf
    assert judged > 350 and 100 < contacts < judged - 100  # both outcomes are well represented


def scenario_for(pose, obstacle):
    gx, gy = pose[0] - 30.0 * math.cos(pose[2]), pose[1] - 30.0 * math.sin(pose[2])  # far behind: never reached
    return {
        "obstacles": [list(obstacle)],
        "start": list(pose),
        "goal": [gx, gy],
        "robot_radius": ROBOT,
        "bounds": [-60.0, -60.0, 60.0, 60.0],
    }


@pytest.mark.parametrize("substeps", [1, 3])
def test_envs_detect_exactly_the_contacts_of_the_arc(substeps):
    """One full step at the commanded (v, w) (acceleration limits lifted) in gym.make and the vector env."""
    rng = np.random.default_rng(substeps)
    cases = []
    while len(cases) < 48:
        pose, v, w, duration, obstacle = grazing_case(rng)
        gap, _ = reference(pose, v, w, duration, obstacle)
        if abs(gap) > BAND:
            cases.append((pose, v, w, duration, obstacle, gap < 0))
    for pose, v, w, duration, obstacle, touches in cases:
        config = {"dt": duration, "substeps": substeps, "robot": {"a_max": 1e6, "alpha_max": 1e6, "w_max": 2.0}}
        scenario = scenario_for(pose, obstacle)
        action = from_command(v, w, mca_gym.make_env_config(config).robot)
        env = gym.make("MCA-LimitCycle-v0", config=config)
        env.reset(options={"scenario": scenario})
        _, _, terminated, _, info = env.step(action)
        vec = gym.make_vec("MCA-LimitCycle-v0", num_envs=1, config=config)
        vec.reset(options={"scenarios": [scenario]})
        _, _, vec_terminated, _, vec_info = vec.step(action[None])
        assert info["collision"] == touches == bool(vec_info["collision"][0])
        assert terminated == touches == bool(vec_terminated[0])
        x, y, _ = env.unwrapped.pose
        assert (x, y) == tuple(vec.unwrapped.poses[0, :2])
        if touches:  # stopped on the arc, touching
            assert math.hypot(x - obstacle[0], y - obstacle[1]) == pytest.approx(ROBOT + THIN, abs=1e-6)


def test_a_turning_robot_no_longer_passes_through_a_thin_obstacle():
    """dt = 1 s, one substep, full turn: the chord misses an obstacle the arc runs 4 cm into."""
    pose, v, w = (0.0, 0.0, 0.0), 0.5, 2.0
    mid = unicycle_step(pose, v, w, 0.5)  # the arc's point farthest from its chord
    chord_mid = np.add(pose[:2], unicycle_step(pose, v, w, 1.0)[:2]) / 2
    outward = np.subtract(mid[:2], chord_mid) / np.hypot(*np.subtract(mid[:2], chord_mid))
    centre = np.array(mid[:2]) + outward * (ROBOT + THIN - 0.04)
    chord_gap = np.hypot(*(centre - chord_mid)) - ROBOT - THIN
    assert chord_gap > 0  # the chord's swept disc stays clear of it
    config = {"dt": 1.0, "robot": {"a_max": 1e6, "alpha_max": 1e6}}
    env = gym.make("MCA-LimitCycle-v0", config=config)
    env.reset(options={"scenario": scenario_for(pose, (*centre, THIN))})
    info = env.step(from_command(v, w, mca_gym.make_env_config(config).robot))[-1]
    assert info["collision"]
