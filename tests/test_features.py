"""The goal-frame policy features: their geometry, and their use in training and loading."""

import math

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
import yaml  # noqa: E402

import mca_gym  # noqa: E402
from baselines.ppo import load_ppo  # noqa: E402
from mca_gym.evaluation import run_episode  # noqa: E402
from mca_gym.policies import ExpertPolicy  # noqa: E402
from train import ppo  # noqa: E402
from train.features import FEATURES_PER_SLOT, GoalFrameFeatures  # noqa: E402


def _extractor(env_id="MCA-LimitCycle-Supervisor-v0"):
    env = gym.make(env_id)
    layout = mca_gym.observation_layout(env)
    return env, layout, GoalFrameFeatures(env.observation_space, layout)


def _features(extractor, layout, obs):
    """(k, 4) extra features in metres for one observation."""
    out = extractor(torch.as_tensor(np.asarray(obs, dtype=np.float32)[None]))[0].numpy()
    np.testing.assert_array_equal(out[: layout.size], obs)  # the raw observation comes first, untouched
    return out[layout.size :].reshape(-1, FEATURES_PER_SLOT) * layout.sensor.position_scale


def _observation(layout, goal_distance, goal_bearing, obstacle, robot_radius=0.2):
    """A hand-made observation: goal at (distance [m], bearing [rad]), one obstacle (x, y, r) [m]."""
    sensor, s = layout.sensor, layout.slices
    obs = np.zeros(layout.size, dtype=np.float32)
    obs[s["goal_distance"]] = goal_distance / sensor.goal_range
    obs[s["goal_bearing"]] = math.cos(goal_bearing), math.sin(goal_bearing)
    obs[s["robot_radius"]] = robot_radius / sensor.radius_scale
    x, y, r = obstacle
    start = s["obstacles"].start
    obs[start : start + 4] = x / sensor.position_scale, y / sensor.position_scale, r / sensor.radius_scale, 1.0
    return obs


def test_features_of_an_obstacle_left_of_the_goal_line():
    """Goal 5 m ahead, obstacle 2 m ahead and 0.5 m left, radius 0.3, robot radius 0.2."""
    _, layout, extractor = _extractor()
    along, across, clearance, past_goal = _features(extractor, layout, _observation(layout, 5.0, 0.0, (2.0, 0.5, 0.3)))[
        0
    ]
    assert along == pytest.approx(2.0, abs=1e-5)
    assert across == pytest.approx(0.5, abs=1e-5)  # left of the line is positive
    assert clearance == pytest.approx(0.0, abs=1e-5)  # the line grazes the inflated disc
    assert past_goal == pytest.approx(-3.0, abs=1e-5)


@pytest.mark.parametrize("turn", [0.7, -2.0, math.pi])
def test_features_do_not_change_when_the_robot_turns(turn):
    """Turning the robot rotates the goal and the obstacle alike in its frame; the goal frame stays."""
    _, layout, extractor = _extractor()
    base = _features(extractor, layout, _observation(layout, 6.0, 0.3, (1.5, -0.8, 0.4)))
    c, s = math.cos(-turn), math.sin(-turn)
    rotated = (1.5 * c - (-0.8) * s, 1.5 * s + (-0.8) * c, 0.4)
    turned = _features(extractor, layout, _observation(layout, 6.0, 0.3 - turn, rotated))
    np.testing.assert_allclose(turned, base, atol=1e-5)


def test_features_match_the_decoded_geometry_along_an_expert_episode():
    env, layout, extractor = _extractor("MCA-LimitCycle-v0")
    expert, (obs, _) = ExpertPolicy.for_env(env), env.reset(seed=3)
    observations, state, start = [obs], None, np.ones(1, dtype=bool)
    for _ in range(150):
        action, state = expert.predict(obs, state, start)
        start[:] = False
        obs, _, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        if terminated or truncated:
            break
    checked = 0
    for obs in observations[::10]:
        fields = layout.decode(obs)
        heading = fields["goal"] / np.linalg.norm(fields["goal"])
        centres, radii, present = fields["obstacles"][:, :2], fields["obstacles"][:, 2], fields["obstacle_mask"]
        along = centres @ heading
        across = centres @ np.array([-heading[1], heading[0]])
        expected = (
            np.stack(
                [along, across, np.abs(across) - radii - fields["robot_radius"], along - fields["goal_distance"]],
                axis=-1,
            )
            * present[:, None]
        )
        np.testing.assert_allclose(_features(extractor, layout, obs), expected, atol=1e-4)
        checked += int(present.any())
    assert checked > 0


def test_empty_slots_give_zero_features():
    env, layout, extractor = _extractor()
    obs = _observation(layout, 4.0, 1.0, (1.0, 1.0, 0.3))
    features = _features(extractor, layout, obs)
    assert np.any(features[0] != 0.0) and np.all(features[1:] == 0.0)


def test_a_layout_of_another_size_is_refused():
    env, layout, _ = _extractor()
    flat = mca_gym.observation_layout(gym.make("MCA-LimitCycle-v0"))
    with pytest.raises(ValueError, match="layout"):
        GoalFrameFeatures(env.observation_space, flat)


def _hyperparams(tmp_path, **changes):
    env_id = "MCA-LimitCycle-Supervisor-v0"
    entry = {**ppo.load_hyperparams(ppo.HYPERPARAMS, env_id), "n_steps": 512, **changes}
    path = tmp_path / "ppo.yml"
    path.write_text(yaml.safe_dump({env_id: entry}))
    return path


def _args(tmp_path, hyperparams):
    return ppo.Args(
        env_id="MCA-LimitCycle-Supervisor-v0",
        hyperparams=hyperparams,
        total_timesteps=1024,
        n_envs=2,
        subproc=False,
        eval_freq=1024,
        eval_episodes=1,
        checkpoint_freq=1024,
        runs_dir=tmp_path,
        progress=False,
    )


def test_a_policy_with_goal_frame_features_trains_saves_and_reloads(tmp_path):
    kwargs = {"net_arch": [32, 32], "features_extractor_class": "GoalFrameFeatures"}
    run = ppo.main(_args(tmp_path, _hyperparams(tmp_path, normalize=False, policy_kwargs=kwargs)))
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    policy = load_ppo(run / "model.zip", env=env)
    assert isinstance(policy.model.policy.features_extractor, GoalFrameFeatures)
    assert policy.normalizer is None
    assert run_episode(env, policy, seed=0).metrics.steps > 0
    (run / "model_vecnormalize.pkl").write_bytes(b"statistics of some other model")
    with pytest.raises(ValueError, match="raw observations"):
        load_ppo(run / "model.zip", env=env)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"policy_kwargs": {"features_extractor_class": "GoalFrameFeatures"}}, "normalize: false"),
        ({"normalize": False, "policy_kwargs": {"features_extractor_class": "Nope"}}, "unknown features_extractor"),
    ],
)
def test_bad_feature_extractor_settings_are_refused(tmp_path, changes, message):
    with pytest.raises(SystemExit, match=message):
        ppo.main(_args(tmp_path, _hyperparams(tmp_path, **changes)))
