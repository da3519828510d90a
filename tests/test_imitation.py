"""Warm starts from a teacher: the WarmStart config, demonstrations, DART and lag, pair weights, losses."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from mca_gym.baselines import make_policy  # noqa: E402
from mca_gym.train import cloning, imitation, rollouts  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.logger import Logger  # noqa: E402

import mca_gym  # noqa: E402
from mca_gym.policies import ExpertPolicy  # noqa: E402


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_behaviour_cloning_moves_the_actor_towards_the_expert(env_id):
    """The expert's own labels become more likely after cloning than under the untrained actor."""
    model = PPO("MlpPolicy", gym.make(env_id), n_steps=64, seed=0, device="cpu")
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    data = rollouts.Demonstrations()
    env = gym.make(env_id)
    supervisor = isinstance(env.action_space, gym.spaces.Discrete)
    rollouts.roll_out(env, ExpertPolicy.for_env(env), None, supervisor, 300, 0, data)
    obs = torch.as_tensor(np.array(data.observations, dtype=np.float32))
    labels = torch.as_tensor(np.array(data.labels))

    def likelihood() -> float:
        with torch.no_grad():
            return model.policy.get_distribution(obs).log_prob(labels).mean().item()

    untrained = likelihood()
    cloning.fit(model, data, epochs=50, seed=0, new=len(data))
    assert likelihood() > untrained + 0.5
    value_net = [k for k in before if k.startswith(("value_net", "mlp_extractor.value_net"))]
    assert value_net and all(torch.equal(before[k], model.policy.state_dict()[k]) for k in value_net)


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_dart_noise_perturbs_what_runs_not_the_labels(env_id):
    """With noise the expert drives elsewhere, and each label is still its clean choice there."""
    env = gym.make(env_id)
    supervisor = isinstance(env.action_space, gym.spaces.Discrete)
    clean, noisy = rollouts.Demonstrations(), rollouts.Demonstrations()
    rollouts.roll_out(env, ExpertPolicy.for_env(env), None, supervisor, 120, 5, clean)
    perturb = rollouts.Perturbation(0.3, 0.0, supervisor, np.random.default_rng(0))
    episodes, _, _ = rollouts.roll_out(env, ExpertPolicy.for_env(env), None, supervisor, 120, 5, noisy, perturb)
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
    data = rollouts.Demonstrations()
    rollouts.roll_out(
        env, ExpertPolicy.for_env(env), None, isinstance(env.action_space, gym.spaces.Discrete), 300, 0, data
    )
    regulariser = cloning.CloningRegulariser(data, coef=1.0, start=0, seed=0)
    regulariser.init_callback(model)
    obs = torch.as_tensor(np.array(data.observations, dtype=np.float32))
    labels = torch.as_tensor(np.array(data.labels))
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}

    def loss() -> float:
        with torch.no_grad():
            return cloning.cloning_loss(model.policy, obs, labels).item()

    untrained = loss()
    regulariser._minimise(batches=300)
    assert loss() < untrained - 0.5
    value_net = [k for k in before if k.startswith(("value_net", "mlp_extractor.value_net"))]
    assert value_net and all(torch.equal(before[k], model.policy.state_dict()[k]) for k in value_net)


def test_cloning_term_follows_every_ppo_update_including_the_last():
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    data = rollouts.Demonstrations()
    rollouts.roll_out(env, ExpertPolicy.for_env(env), None, True, 100, 0, data)
    regulariser = cloning.CloningRegulariser(data, coef=1.0, start=0, seed=0)
    model.learn(total_timesteps=192, callback=regulariser)
    assert model._n_updates == 3 and regulariser.updates_seen == 3


def test_supervisor_dart_can_leave_out_pairs_whose_previous_controller_was_a_random_one():
    """With fit_after_random off, exactly the pairs whose observed previous controller is not the expert's go."""
    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    previous = mca_gym.observation_layout(env.unwrapped).slices["previous_mode"]
    data = rollouts.Demonstrations()
    perturb = rollouts.Perturbation(0.3, 0.0, True, np.random.default_rng(0))
    config = imitation.WarmStart(steps=120, noise=0.3, fit_after_random=False)
    episodes, _, _ = rollouts.roll_out(env, ExpertPolicy.for_env(env), None, True, 120, 5, data, perturb, config)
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
    data = rollouts.Demonstrations()
    config = imitation.WarmStart(steps=120, switch_weight=8.0)
    episodes, _, _ = rollouts.roll_out(env, ExpertPolicy.for_env(env), None, True, 120, 5, data, config=config)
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
    data = rollouts.Demonstrations()
    lag = rollouts.Perturbation(0.0, 0.5, True, np.random.default_rng(0))
    config = imitation.WarmStart(steps=1500, switch_weight=8.0, lag=0.5)
    episodes, successes, _ = rollouts.roll_out(env, ExpertPolicy.for_env(env), None, True, 1500, 5, data, lag, config)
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


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"steps": 10, "lag": 1.0}, "WarmStart.lag"),
        ({"steps": 10, "noise": 1.5}, "WarmStart.noise"),
        ({"steps": 10, "switch_weight": 0.0}, "WarmStart.switch_weight"),
        ({"steps": 10, "coef": float("nan")}, "WarmStart.coef"),
        ({"steps": -1}, "WarmStart.steps"),
        ({"steps": 10, "epochs": 0}, "WarmStart.epochs"),
        ({"steps": 10.0}, "WarmStart.steps must be an integer"),
        ({"dagger_rounds": 2}, "needs warm_start.steps"),
        ({"noise": 0.2}, "needs warm_start.steps"),
        ({"coef": 0.5}, "needs warm_start.steps"),
        ({"lag": 0.5}, "needs warm_start.steps"),
        ({"fit_after_random": False}, "needs warm_start.steps"),
        ({"steps": 10, "teacher": "dwa"}, "warm_start.teacher must be one of expert, "),
        ({"steps": 10, "teacher": "expert-margin:-0.05"}, r"or expert-margin:M \(a safety margin M >= 0"),
    ],
)
def test_warm_start_config_refuses_what_could_not_work(fields, match):
    with pytest.raises(ValueError, match=match):
        imitation.WarmStart(**fields)


@pytest.mark.parametrize("fields", [{"lag": 0.5}, {"switch_weight": 5.0}, {"fit_after_random": False}])
def test_supervisor_only_fields_are_refused_on_the_flat_task(fields):
    config = imitation.WarmStart(steps=10, **fields)
    with pytest.raises(ValueError, match="supervisor task only"):
        imitation.warm_start(None, "MCA-LimitCycle-v0", config, seed=0)
    config.check_task(True, "MCA-LimitCycle-Supervisor-v0")  # accepted where they apply


def test_pair_weights_follow_what_ran_the_step_before():
    config = imitation.WarmStart(steps=10, fit_after_random=False, switch_weight=4.0)
    assert rollouts.pair_weight(config, rollouts.RANDOM, False, True) == 0.0
    assert rollouts.pair_weight(config, rollouts.LAG, True, True) == 1.0
    assert rollouts.pair_weight(config, rollouts.EXPERT, False, True) == 4.0
    assert rollouts.pair_weight(config, None, True, False) == 4.0
    assert rollouts.pair_weight(config, rollouts.EXPERT, False, False) == 1.0
    assert rollouts.pair_weight(imitation.WarmStart(steps=10), rollouts.RANDOM, False, False) == 1.0


def test_weighted_cloning_loss_is_the_weighted_mean_negative_log_likelihood():
    model = PPO("MlpPolicy", gym.make("MCA-LimitCycle-Supervisor-v0"), n_steps=64, seed=0, device="cpu")
    obs = torch.as_tensor(np.array([model.observation_space.sample() for _ in range(4)], dtype=np.float32))
    labels = torch.as_tensor([0, 1, 2, 0])
    with torch.no_grad():
        nll = -model.policy.get_distribution(obs).log_prob(labels)
        weights = torch.as_tensor([0.5, 2.0, 1.0, 0.5])
        weighted = cloning.cloning_loss(model.policy, obs, labels, weights).item()
        plain = cloning.cloning_loss(model.policy, obs, labels).item()
    assert weighted == pytest.approx((weights * nll).mean().item())
    assert plain == pytest.approx(nll.mean().item())


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_demonstrations_in_many_worlds_are_each_seeds_episode(env_id):
    """Without noise, world i's pairs are the expert's pairs of episode ``first_seed + i`` in ``gym.make``."""
    envs = gym.make_vec(env_id, num_envs=3, autoreset_mode="Disabled")
    supervisor = isinstance(envs.single_action_space, gym.spaces.Discrete)
    batched = rollouts.Demonstrations()
    episodes, _, next_seed = rollouts.roll_out_worlds(
        envs, ExpertPolicy.for_env(envs), None, supervisor, 150, 7, batched
    )
    assert (episodes, next_seed, len(batched)) == (0, 10, 150)  # 50 steps each: no episode ended
    for i in range(3):
        single, env = rollouts.Demonstrations(), gym.make(env_id)
        rollouts.roll_out(env, ExpertPolicy.for_env(env), None, supervisor, 50, 7 + i, single)
        np.testing.assert_allclose(np.array(batched.observations[i::3]), np.array(single.observations), atol=1e-5)
        np.testing.assert_allclose(np.array(batched.labels[i::3]), np.array(single.labels), atol=1e-5)


def test_demonstrations_in_many_worlds_hand_out_new_seeds_and_repeat():
    """Ended episodes are replaced by the next seeds; the same seed gives the same pairs, noise included."""

    def collect() -> tuple[tuple[int, int, int], rollouts.Demonstrations]:
        envs = gym.make_vec("MCA-LimitCycle-Supervisor-v0", num_envs=4, autoreset_mode="Disabled")
        data = rollouts.Demonstrations()
        perturb = rollouts.Perturbation(0.2, 0.3, True, np.random.default_rng(0))
        config = imitation.WarmStart(steps=1, noise=0.2, lag=0.3, switch_weight=4.0)
        out = rollouts.roll_out_worlds(envs, ExpertPolicy.for_env(envs), None, True, 1203, 5, data, perturb, config)
        return out, data

    (episodes, successes, next_seed), data = collect()
    assert len(data) == 1203 and episodes >= 4 and 0 < successes <= episodes and next_seed == 5 + 4 + episodes
    assert set(data.weights) >= {1.0, 4.0}
    (again, _, _), repeat = collect()
    assert again == episodes and np.array_equal(np.array(repeat.observations), np.array(data.observations))
    assert repeat.labels == data.labels and repeat.weights == data.weights


def test_a_glc_teacher_labels_its_own_episodes_in_one_world_and_in_many():
    """Without noise, world i's pairs are the gLC* policy's own episode of seed ``first_seed + i`` in ``gym.make``."""
    envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=2, autoreset_mode="Disabled")
    batched = rollouts.Demonstrations()
    rollouts.roll_out_worlds(envs, make_policy("glc", envs), None, False, 160, 3, batched)
    for i in range(2):
        env = gym.make("MCA-LimitCycle-v0")
        single = rollouts.Demonstrations()
        rollouts.roll_out(env, make_policy("glc", env), None, False, 80, 3 + i, single)
        np.testing.assert_allclose(np.array(batched.observations[i::2]), np.array(single.observations), atol=1e-5)
        np.testing.assert_allclose(np.array(batched.labels[i::2]), np.array(single.labels), atol=1e-5)
        env = gym.make("MCA-LimitCycle-v0")
        obs, _ = env.reset(seed=3 + i)
        glc, expert, state, expert_state, differ = make_policy("glc", env), ExpertPolicy.for_env(env), None, None, 0
        for t, label in enumerate(single.labels):
            action, state = glc.predict(obs, state, np.array([t == 0]))
            np.testing.assert_array_equal(action, label)
            expert_action, expert_state = expert.predict(obs, expert_state, np.array([t == 0]))
            differ += not np.allclose(expert_action, label)
            obs, *_ = env.step(action)
        assert differ > 0  # the labels are the planner's, not the expert's


def test_the_expert_with_another_margin_labels_with_its_own_limit_cycles():
    model = PPO("MlpPolicy", gym.make("MCA-LimitCycle-v0"), n_steps=64, seed=0, device="cpu")
    data = {}
    for teacher in ("expert", "expert-margin:0.15"):
        config = imitation.WarmStart(steps=400, epochs=1, noise=0.0, teacher=teacher, num_envs=2)
        reports, data[teacher] = imitation.warm_start(model, "MCA-LimitCycle-v0", config, seed=0)
        assert [r.driver for r in reports] == [teacher] and len(data[teacher]) == 400
    # the same first states, then labels that part where an obstacle comes within the influence circles
    labels = [np.array(data[t].labels) for t in ("expert", "expert-margin:0.15")]
    np.testing.assert_array_equal(labels[0][:2], labels[1][:2])
    assert not np.array_equal(labels[0], labels[1])


def test_warm_start_reports_its_teacher_as_round_zeros_driver():
    model = PPO("MlpPolicy", gym.make("MCA-LimitCycle-v0"), n_steps=64, seed=0, device="cpu")
    config = imitation.WarmStart(steps=120, epochs=1, noise=0.2, teacher="glc", num_envs=2)
    reports, data = imitation.warm_start(model, "MCA-LimitCycle-v0", config, seed=0)
    assert [r.driver for r in reports] == ["glc"] and len(data) == 120


def test_demonstrations_in_processes_are_each_processs_share_on_its_seeds():
    """Process k drives its share of the pairs on every processes-th seed from first_seed + k (rng [seed, k])."""
    config = imitation.WarmStart(steps=301, noise=0.2, num_envs=2, processes=2)
    data = rollouts.Demonstrations()
    episodes, successes, next_seed = rollouts.roll_out_in_processes("MCA-LimitCycle-v0", None, config, 3, 40, data)
    expected, total = rollouts.Demonstrations(), [0, 0, 0]
    for k, share in enumerate([151, 150]):
        envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=2, autoreset_mode="Disabled")
        perturb = rollouts.Perturbation(0.2, 0.0, False, np.random.default_rng([3, k]))
        out = rollouts.roll_out_worlds(
            envs, ExpertPolicy.for_env(envs), None, False, share, 40 + k, expected, perturb, config, seed_step=2
        )
        total = [total[0] + out[0], total[1] + out[1], max(total[2], out[2])]
    assert len(data) == 301 and (episodes, successes, next_seed) == tuple(total)
    np.testing.assert_array_equal(np.array(data.observations), np.array(expected.observations))
    np.testing.assert_array_equal(np.array(data.labels), np.array(expected.labels))
    assert data.weights == expected.weights
    first = gym.make_vec("MCA-LimitCycle-v0", num_envs=2, autoreset_mode="Disabled").reset(seed=[40, 42])[0]
    second = gym.make_vec("MCA-LimitCycle-v0", num_envs=2, autoreset_mode="Disabled").reset(seed=[41, 43])[0]
    np.testing.assert_array_equal(np.array(data.observations[:2]), first)  # process 0's worlds: seeds 40 and 42
    np.testing.assert_array_equal(np.array(data.observations[151:153]), second)  # process 1's: 41 and 43
