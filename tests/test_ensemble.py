"""Ensembles of PPO models: the medoid (Box) and soft vote (Discrete) rules, names and refusals."""

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from mca_gym.baselines import ensemble  # noqa: E402
from mca_gym.baselines.ppo import SHIPPED  # noqa: E402

from mca_gym import baselines  # noqa: E402

BOX = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
OBS = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)


class Fixed:
    """A stand-in member with a fixed deterministic action per env."""

    def __init__(self, actions, action_space=BOX, observation_space=OBS):
        self.actions = np.asarray(actions, dtype=np.float32)
        self.model = SimpleNamespace(action_space=action_space, observation_space=observation_space)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.actions[: len(np.atleast_2d(observation))], state


def test_the_medoid_takes_the_action_of_the_member_nearest_the_others():
    # env 0: two members turn left, one right; env 1: the third member sits between the other two
    left, right = [0.5, 0.8], [0.5, -0.8]
    members = [Fixed([left, [0.2, 0.0]]), Fixed([right, [0.0, 0.0]]), Fixed([[0.5, 0.7], [0.1, 0.0]])]
    actions, _ = ensemble.EnsemblePolicy(members).predict(np.zeros((2, 3)))
    np.testing.assert_array_equal(actions[0], np.float32([0.5, 0.7]))  # a left turn, not their mean
    np.testing.assert_array_equal(actions[1], np.float32([0.1, 0.0]))
    assert np.mean([left, right, [0.5, 0.7]], axis=0)[1] != pytest.approx(actions[0][1])


def test_the_medoid_of_one_observation_is_one_action():
    members = [Fixed([[0.1, 0.2]]), Fixed([[0.1, 0.2]]), Fixed([[0.9, 0.9]])]
    action, _ = ensemble.EnsemblePolicy(members).predict(np.zeros(3))
    assert action.shape == (2,)
    np.testing.assert_array_equal(action, np.float32([0.1, 0.2]))


def test_the_soft_vote_weighs_the_members_confidence(monkeypatch):
    """One sure member outvotes two unsure ones: the mean probability, not the count of argmaxes."""
    discrete = gym.spaces.Discrete(3)
    members = [Fixed([[0]], action_space=discrete) for _ in range(3)]
    table = {id(members[0]): [0.9, 0.05, 0.05], id(members[1]): [0.3, 0.4, 0.3], id(members[2]): [0.3, 0.4, 0.3]}
    monkeypatch.setattr(ensemble, "_probabilities", lambda member, obs: np.tile(table[id(member)], (len(obs), 1)))
    action, _ = ensemble.EnsemblePolicy(members).predict(np.zeros((4, 3)))
    np.testing.assert_array_equal(action, [0, 0, 0, 0])  # mean: 0.50, 0.28, 0.22


def test_three_copies_of_one_model_act_as_that_model():
    """The vote of identical members is the member's own deterministic action, on both tasks."""
    for name in ("ppo", "ppo-supervisor"):
        envs = gym.make_vec(baselines.env_id_for(name, "MCA-LimitCycle-v0"), num_envs=6)
        obs, _ = envs.reset(seed=4)
        path = str(SHIPPED[name])
        joined = baselines.make_policy(f"{name}-ensemble:{path},{path},{path}", envs)
        single = baselines.make_policy(name, envs)
        for _ in range(5):
            ours, _ = joined.predict(obs, deterministic=True)
            theirs, _ = single.predict(obs, deterministic=True)
            np.testing.assert_array_equal(ours, theirs)
            obs, *_ = envs.step(theirs)


def test_an_ensemble_is_named_and_routed_to_its_task():
    path = str(SHIPPED["ppo-supervisor"])
    name = f"ppo-supervisor-ensemble:{path},{path}"
    assert baselines.is_policy(name)
    assert not baselines.is_policy("ppo-supervisor-ensemble")
    assert baselines.env_id_for(name, "MCA-LimitCycle-Dense-v0") == "MCA-LimitCycle-Supervisor-Dense-v0"
    assert baselines.env_id_for(f"ppo-ensemble:{path}", "MCA-LimitCycle-v0") == "MCA-LimitCycle-v0"


def test_bad_ensembles_are_refused():
    with pytest.raises(ValueError, match="at least 2 members"):
        ensemble.EnsemblePolicy([Fixed([[0, 0]])])
    with pytest.raises(ValueError, match="needs at least 3 members"):
        ensemble.EnsemblePolicy([Fixed([[0, 0]]), Fixed([[0, 0]])])
    with pytest.raises(ValueError, match="member 1 has action_space"):
        ensemble.EnsemblePolicy([Fixed([[0, 0]]), Fixed([[0]], action_space=gym.spaces.Discrete(3))])
    with pytest.raises(ValueError, match="deterministically only"):
        ensemble.EnsemblePolicy([Fixed([[0, 0]])] * 3).predict(np.zeros(3), deterministic=False)
    with pytest.raises(ValueError, match="evaluate it on the task it was trained on"):
        env = gym.make("MCA-LimitCycle-v0")
        baselines.make_policy(f"ppo-ensemble:{SHIPPED['ppo-supervisor']},{SHIPPED['ppo']}", env)
