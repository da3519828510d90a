"""Warm starts from the expert: demonstrations, DART, lag and wrong-side perturbations, side pairs, weights, losses."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from mca_gym.train import imitation  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.logger import Logger  # noqa: E402

import mca_gym  # noqa: E402
from mca_gym.policies import ExpertPolicy  # noqa: E402


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_behaviour_cloning_moves_the_actor_towards_the_expert(env_id):
    """The expert's own labels become more likely after cloning than under the untrained actor."""
    model = PPO("MlpPolicy", gym.make(env_id), n_steps=64, seed=0, device="cpu")
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    data = imitation.Demonstrations()
    env = gym.make(env_id)
    supervisor = isinstance(env.action_space, gym.spaces.Discrete)
    imitation._roll_out(env, ExpertPolicy.for_env(env), None, supervisor, 300, 0, data)
    obs = torch.as_tensor(np.array(data.observations, dtype=np.float32))
    labels = torch.as_tensor(np.array(data.labels))

    def likelihood() -> float:
        with torch.no_grad():
            return model.policy.get_distribution(obs).log_prob(labels).mean().item()

    untrained = likelihood()
    imitation._fit(model, data, epochs=50, seed=0, new=len(data))
    assert likelihood() > untrained + 0.5
    value_net = [k for k in before if k.startswith(("value_net", "mlp_extractor.value_net"))]
    assert value_net and all(torch.equal(before[k], model.policy.state_dict()[k]) for k in value_net)


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_dart_noise_perturbs_what_runs_not_the_labels(env_id):
    """With noise the expert drives elsewhere, and each label is still its clean choice there."""
    env = gym.make(env_id)
    supervisor = isinstance(env.action_space, gym.spaces.Discrete)
    clean, noisy = imitation.Demonstrations(), imitation.Demonstrations()
    imitation._roll_out(env, ExpertPolicy.for_env(env), None, supervisor, 120, 5, clean)
    perturb = imitation._perturbation(0.3, supervisor, np.random.default_rng(0))
    episodes, _, _ = imitation._roll_out(env, ExpertPolicy.for_env(env), None, supervisor, 120, 5, noisy, perturb)
    assert episodes == 0  # one episode throughout, so the replay below needs no reset
    assert set(noisy.weights) == {1.0}  # by default every pair is fitted, with the same weight
    assert not np.allclose(clean.observations[-1], noisy.observations[-1])
    replay, state = ExpertPolicy.for_env(env), None
    for i, (obs, label) in enumerate(zip(noisy.observations, noisy.labels, strict=True)):
        action, state = replay.predict(obs, state, np.array([i == 0]))
        np.testing.assert_array_equal(int(state.modes[0]) if supervisor else action, label)


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_cloning_term_moves_only_the_actor_towards_the_labels(env_id):
    model = PPO("MlpPolicy", gym.make(env_id), n_steps=64, seed=0, device="cpu")
    model.set_logger(Logger(folder=None, output_formats=[]))
    env = gym.make(env_id)
    data = imitation.Demonstrations()
    imitation._roll_out(
        env, ExpertPolicy.for_env(env), None, isinstance(env.action_space, gym.spaces.Discrete), 300, 0, data
    )
    regulariser = imitation.CloningRegulariser(data, coef=1.0, start=0, seed=0)
    regulariser.init_callback(model)
    obs = torch.as_tensor(np.array(data.observations, dtype=np.float32))
    labels = torch.as_tensor(np.array(data.labels))
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}

    def loss() -> float:
        with torch.no_grad():
            return imitation.cloning_loss(model.policy, obs, labels).item()

    untrained = loss()
    regulariser._minimise(batches=300)
    assert loss() < untrained - 0.5
    value_net = [k for k in before if k.startswith(("value_net", "mlp_extractor.value_net"))]
    assert value_net and all(torch.equal(before[k], model.policy.state_dict()[k]) for k in value_net)


def test_cloning_term_follows_every_ppo_update_including_the_last():
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    data = imitation.Demonstrations()
    imitation._roll_out(env, ExpertPolicy.for_env(env), None, True, 100, 0, data)
    regulariser = imitation.CloningRegulariser(data, coef=1.0, start=0, seed=0)
    model.learn(total_timesteps=192, callback=regulariser)
    assert model._n_updates == 3 and regulariser.updates_seen == 3


def test_supervisor_dart_can_leave_out_pairs_whose_previous_controller_was_a_random_one():
    """With fit_after_random off, exactly the pairs whose observed previous controller is not the expert's go."""
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    previous = mca_gym.observation_layout(env.unwrapped).slices["previous_mode"]
    data = imitation.Demonstrations()
    perturb = imitation._perturbation(0.3, True, np.random.default_rng(0))
    episodes, _, _ = imitation._roll_out(env, ExpertPolicy.for_env(env), None, True, 120, 5, data, perturb, False)
    assert episodes == 0  # one episode: each pair's predecessor is the step before it
    for i in range(1, len(data)):
        observed = int(np.argmax(data.observations[i][previous]))
        assert (data.weights[i] > 0) == (observed == data.labels[i - 1]), i
    assert 0 < data.weights.count(0.0) < len(data)
    obs, labels, weights = data.training_set()
    assert len(obs) == len(labels) == len(weights) == len(data) - data.weights.count(0.0)


def test_supervisor_switch_weight_marks_the_experts_switches_and_the_first_pick():
    """Weight W goes to the pairs whose label the observed previous controller does not give away.

    Those are the expert's switches (the label differs from the controller it ran the step
    before) and the episode's first pair, whose observation holds no previous controller.
    """
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    previous = mca_gym.observation_layout(env.unwrapped).slices["previous_mode"]
    data = imitation.Demonstrations()
    episodes, _, _ = imitation._roll_out(env, ExpertPolicy.for_env(env), None, True, 120, 5, data, switch_weight=8.0)
    assert episodes == 0
    switches = [i for i in range(1, len(data)) if data.labels[i] != data.labels[i - 1]]
    assert switches and [i for i, w in enumerate(data.weights) if w == 8.0] == [0, *switches]
    assert not data.observations[0][previous].any()
    assert all(int(np.argmax(data.observations[i][previous])) == data.labels[i - 1] for i in switches)
    _, _, weights = data.training_set()
    assert weights.mean() == pytest.approx(1.0)
    assert weights.max() / weights.min() == pytest.approx(8.0)


def test_lag_runs_the_old_controller_where_the_expert_switches():
    """After a lag the observation shows the controller the expert left, and the label is its new one."""
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    previous = mca_gym.observation_layout(env.unwrapped).slices["previous_mode"]
    rng = np.random.default_rng(0)
    data = imitation.Demonstrations()
    episodes, successes, _ = imitation._roll_out(
        env, ExpertPolicy.for_env(env), None, True, 1500, 5, data, switch_weight=8.0, lags=lambda: rng.random() < 0.5
    )
    assert episodes > 0 and successes == episodes  # a one-step delay of a switch stays safe
    obs = np.array(data.observations)
    ran = np.where(obs[:, previous].max(axis=1) > 0.5, obs[:, previous].argmax(axis=1), -1)
    labels, weights = np.array(data.labels), np.array(data.weights)
    lags = [i for i in range(1, len(data)) if ran[i] != -1 and ran[i] != labels[i - 1]]
    assert lags, "no switch was delayed"
    for i in lags:  # the controller that ran is the one of the step before, which the expert had left
        assert ran[i] == ran[i - 1] != labels[i - 1] == labels[i]
    # the expert's own switches and first picks weigh W; the corrections after a lag do not
    own_decisions = (ran != labels) & ~np.isin(np.arange(len(data)), lags)
    assert set(weights[own_decisions]) == {8.0} and set(weights[~own_decisions]) == {1.0}


def test_wrong_side_runs_the_other_avoidance_where_the_expert_enters_one():
    """After a wrong side the observation shows the other avoidance, and the label is the expert's side."""
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    previous = mca_gym.observation_layout(env.unwrapped).slices["previous_mode"]
    rng = np.random.default_rng(0)
    data = imitation.Demonstrations()
    imitation._roll_out(
        env,
        ExpertPolicy.for_env(env),
        None,
        True,
        1500,
        5,
        data,
        switch_weight=8.0,
        wrong_sides=lambda: rng.random() < 0.5,
    )
    obs = np.array(data.observations)
    ran = np.where(obs[:, previous].max(axis=1) > 0.5, obs[:, previous].argmax(axis=1), -1)
    labels, weights = np.array(data.labels), np.array(data.weights)
    detours = [i for i in range(1, len(data)) if ran[i] != -1 and ran[i] != labels[i - 1]]
    assert detours, "no entry ran the other side"
    for i in detours:  # entered from attraction, on the side opposite to the expert's
        assert ran[i - 1] == 0 and {int(ran[i]), int(labels[i - 1])} == {1, 2}
        assert weights[i] == 1.0  # a correction, not one of the expert's own decisions
    # without a lag the wrong side runs one step: the next pair's previous controller is the expert's
    assert all(ran[i + 1] == labels[i] for i in detours if i + 1 < len(data) and ran[i + 1] != -1)


def test_lag_and_wrong_side_need_the_supervisor_task_and_a_probability():
    with pytest.raises(ValueError, match="supervisor task"):
        imitation.warm_start(None, "MCA-LimitCycle-v0", steps=10, epochs=1, seed=0, lag=0.5)
    with pytest.raises(ValueError, match="lag must be"):
        imitation.warm_start(None, "MCA-LimitCycle-Supervisor-v0", steps=10, epochs=1, seed=0, lag=1.0)
    with pytest.raises(ValueError, match="supervisor task"):
        imitation.warm_start(None, "MCA-LimitCycle-v0", steps=10, epochs=1, seed=0, wrong_side=0.5)
    with pytest.raises(ValueError, match="wrong_side must be"):
        imitation.warm_start(None, "MCA-LimitCycle-Supervisor-v0", steps=10, epochs=1, seed=0, wrong_side=1.5)


def test_weighted_cloning_loss_is_the_weighted_mean_negative_log_likelihood():
    model = PPO("MlpPolicy", gym.make("MCA-LimitCycle-Supervisor-v0"), n_steps=64, seed=0, device="cpu")
    obs = torch.as_tensor(np.array([model.observation_space.sample() for _ in range(4)], dtype=np.float32))
    labels = torch.as_tensor([0, 1, 2, 0])
    with torch.no_grad():
        nll = -model.policy.get_distribution(obs).log_prob(labels)
        weights = torch.as_tensor([0.5, 2.0, 1.0, 0.5])
        weighted = imitation.cloning_loss(model.policy, obs, labels, weights).item()
        plain = imitation.cloning_loss(model.policy, obs, labels).item()
    assert weighted == pytest.approx((weights * nll).mean().item())
    assert plain == pytest.approx(nll.mean().item())


def test_side_pairs_copy_the_avoidance_states_as_entries_with_the_side_as_label():
    """Where the expert holds an avoidance, a side pair follows: same state, previous shown as attraction."""
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    previous = mca_gym.observation_layout(env.unwrapped).slices["previous_mode"]
    data = imitation.Demonstrations()
    imitation._roll_out(env, ExpertPolicy.for_env(env), None, True, 1000, 5, data, side_weight=2.0)
    obs, labels, weights = np.array(data.observations), np.array(data.labels), np.array(data.weights)
    side = np.flatnonzero(labels >= imitation.SIDE_LABEL_OFFSET)
    held = [i for i in range(len(data)) if labels[i] in (1, 2) and obs[i, previous].argmax() == labels[i]]
    assert len(side) == len(held) > 0 and np.array_equal(side, np.array(held) + 1)
    for i in side:
        assert labels[i] == labels[i - 1] + imitation.SIDE_LABEL_OFFSET and weights[i] == 2.0
        assert np.array_equal(obs[i, previous], [1.0, 0.0, 0.0])  # shown as attraction, as at an entry
        rest = np.ones(obs.shape[1], dtype=bool)
        rest[previous] = False
        assert np.array_equal(obs[i, rest], obs[i - 1, rest])


def test_side_labels_count_only_the_side_given_avoidance():
    """log p(side) - log(p(cw) + p(ccw)): the attraction probability does not enter."""
    model = PPO("MlpPolicy", gym.make("MCA-LimitCycle-Supervisor-v0"), n_steps=64, seed=0, device="cpu")
    obs = torch.as_tensor(np.array([model.observation_space.sample() for _ in range(4)], dtype=np.float32))
    labels = torch.as_tensor([0, 1, 1 + imitation.SIDE_LABEL_OFFSET, 2 + imitation.SIDE_LABEL_OFFSET])
    with torch.no_grad():
        p = model.policy.get_distribution(obs).distribution.probs
        expected = -torch.log(
            torch.stack([p[0, 0], p[1, 1], p[2, 1] / (p[2, 1] + p[2, 2]), p[3, 2] / (p[3, 1] + p[3, 2])])
        )
        loss = imitation.cloning_loss(model.policy, obs, labels).item()
    assert loss == pytest.approx(expected.mean().item(), rel=1e-5)


def test_side_weight_needs_the_supervisor_task_and_a_non_negative_number():
    with pytest.raises(ValueError, match="supervisor task"):
        imitation.warm_start(None, "MCA-LimitCycle-v0", steps=10, epochs=1, seed=0, side_weight=1.0)
    with pytest.raises(ValueError, match="side_weight must be"):
        imitation.warm_start(None, "MCA-LimitCycle-Supervisor-v0", steps=10, epochs=1, seed=0, side_weight=-1.0)


def test_dart_noise_must_be_a_probability_or_small_std():
    with pytest.raises(ValueError, match="noise"):
        imitation.warm_start(None, "MCA-LimitCycle-v0", steps=10, epochs=1, seed=0, noise=1.5)
