"""The obstacle-set encoder: invariant to the slots' order, blind to empty slots, other fields kept."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from mca_gym.train.extractors import ObstacleSetExtractor  # noqa: E402

import mca_gym  # noqa: E402

K = 5
SLOTS = mca_gym.observation_layout(gym.make("MCA-LimitCycle-v0")).slices["obstacles"]


def _extractor_and_observations(filled: int):
    env = gym.make("MCA-LimitCycle-v0")
    torch.manual_seed(0)
    extractor = ObstacleSetExtractor(env.observation_space, n_obstacles=K, hidden=16)
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (32, env.observation_space.shape[0])).astype(np.float32)
    slots = obs[:, SLOTS].reshape(32, K, 4)
    slots[:, :, 3] = np.arange(K) < filled  # the first `filled` slots hold an obstacle
    return extractor, env.observation_space.shape[0], obs


def test_the_features_do_not_depend_on_the_order_of_the_slots():
    extractor, _, obs = _extractor_and_observations(filled=K)
    permuted = obs.copy()
    slots = permuted[:, SLOTS].reshape(32, K, 4)
    slots[:] = slots[:, [3, 0, 4, 1, 2]]
    assert not np.array_equal(obs, permuted)
    a, b = (extractor(torch.as_tensor(o)) for o in (obs, permuted))
    torch.testing.assert_close(a, b, rtol=0, atol=1e-6)  # sums in another order: last-bit differences


def test_empty_slots_are_ignored_and_the_other_fields_pass_through():
    extractor, size, obs = _extractor_and_observations(filled=2)
    padded = obs.copy()
    slots = padded[:, SLOTS].reshape(32, K, 4)
    slots[:, 2:, :3] = 0.7  # what an empty slot holds must not matter
    a, b = (extractor(torch.as_tensor(o)) for o in (obs, padded))
    assert torch.equal(a, b)
    assert a.shape == (32, size - 4 * K + 2 * 16) == (32, extractor.features_dim)
    rest = np.concatenate([obs[:, : SLOTS.start], obs[:, SLOTS.stop :]], axis=1)
    assert torch.equal(a[:, : rest.shape[1]], torch.as_tensor(rest))


def test_no_obstacle_at_all_gives_the_empty_set_features():
    extractor, _, obs = _extractor_and_observations(filled=0)
    features = extractor(torch.as_tensor(obs))
    assert torch.all(features[:, -32:-16] == 0) and torch.all(features[:, -16:] == -1)


@pytest.mark.parametrize(
    ("space", "kwargs", "match"),
    [
        (gym.spaces.Box(-1, 1, (4, 4)), {}, "flat Box"),
        (gym.spaces.Box(-1, 1, (20,)), {}, "no room for 5 obstacle slots"),
        (gym.spaces.Box(-1, 1, (58,)), {"hidden": 0}, ">= 1"),
    ],
)
def test_observations_it_cannot_read_are_refused(space, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ObstacleSetExtractor(space, **kwargs)
