"""The mixture actor: its density, its deterministic action, its draws, and a model that saves and loads."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from mca_gym.train.mixture import MixtureGaussianDistribution, MixturePolicy  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.distributions import DiagGaussianDistribution  # noqa: E402

import mca_gym  # noqa: E402, F401


def _mixture(means, logits, log_std):
    """A 2-action mixture set from (B, K, 2) means, (B, K) logits and (K, 2) log standard deviations."""
    means, logits = torch.as_tensor(means, dtype=torch.float32), torch.as_tensor(logits, dtype=torch.float32)
    k = means.shape[1]
    dist = MixtureGaussianDistribution(2, k)
    return dist.proba_distribution(torch.cat([means.reshape(len(means), -1), logits], 1), torch.as_tensor(log_std))


def test_the_log_probability_is_the_weighted_sum_of_the_component_densities():
    torch.manual_seed(0)
    means, logits, log_std = torch.randn(5, 3, 2), 2 * torch.randn(5, 3), 0.5 * torch.randn(3, 2)
    dist = _mixture(means, logits, log_std)
    actions = torch.randn(5, 2)
    weights = torch.softmax(logits, -1)
    density = sum(
        weights[:, k] * torch.distributions.Normal(means[:, k], log_std[k].exp()).log_prob(actions).sum(-1).exp()
        for k in range(3)
    )
    torch.testing.assert_close(dist.log_prob(actions), density.log())


def test_one_component_is_sb3s_diagonal_gaussian():
    torch.manual_seed(1)
    means, log_std, actions = torch.randn(4, 2), torch.randn(2), torch.randn(4, 2)
    mixture = _mixture(means[:, None], torch.zeros(4, 1), log_std[None])
    gaussian = DiagGaussianDistribution(2).proba_distribution(means, log_std)
    torch.testing.assert_close(mixture.log_prob(actions), gaussian.log_prob(actions))
    assert torch.equal(mixture.mode(), gaussian.mode())


def test_the_deterministic_action_is_the_mean_of_the_most_probable_component():
    means = [[[0.5, 1.0], [0.5, -1.0]], [[0.2, 0.8], [0.3, -0.9]]]
    dist = _mixture(means, [[0.1, 0.3], [2.0, -1.0]], torch.full((2, 2), -1.0))
    assert torch.equal(dist.mode(), torch.tensor([[0.5, -1.0], [0.2, 0.8]]))  # not the average (0.5, 0)
    assert torch.equal(dist.get_actions(deterministic=True), dist.mode())


def test_draws_pick_each_component_by_its_weight():
    n = 20_000
    dist = _mixture(
        np.tile([[[0.0, 3.0], [0.0, -3.0]]], (n, 1, 1)),
        np.tile([[np.log(0.8), np.log(0.2)]], (n, 1)),
        torch.full((2, 2), -2.0),
    )
    torch.manual_seed(2)
    w = dist.sample()[:, 1]
    assert abs(float((w > 0).float().mean()) - 0.8) < 0.01  # 20,000 draws: the standard error is 0.003
    assert float(w[w > 0].std()) == pytest.approx(np.exp(-2.0), rel=0.05)


def test_a_model_saves_and_loads_with_its_components(tmp_path):
    env = gym.make("MCA-LimitCycle-v0")
    kwargs = {"n_components": 3, "net_arch": [16, 16], "log_std_init": -0.5}
    model = PPO(MixturePolicy, env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu", policy_kwargs=kwargs)
    assert model.policy.log_std.shape == (3, 2) and model.policy.action_net.out_features == 3 * 2 + 3
    model.learn(128)
    model.save(tmp_path / "mixture.zip")
    loaded = PPO.load(tmp_path / "mixture.zip", device="cpu")
    assert isinstance(loaded.policy, MixturePolicy) and loaded.policy.n_components == 3
    obs, _ = env.reset(seed=0)
    assert np.array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: MixtureGaussianDistribution(2, 0), "n_components >= 1"),
        (lambda: PPO(MixturePolicy, gym.make("MCA-LimitCycle-Supervisor-v0"), device="cpu"), "flat Box action space"),
    ],
)
def test_what_it_cannot_model_is_refused(make, match):
    with pytest.raises(ValueError, match=match):
        make()
