"""PPO end to end on both tasks: train a few thousand steps, save, reload, evaluate 3 episodes."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
import yaml  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.logger import Logger  # noqa: E402

from baselines.ppo import load_ppo  # noqa: E402
from mca_gym.evaluation import run_episode  # noqa: E402
from mca_gym.policies import ExpertPolicy  # noqa: E402
from train import imitation, ppo  # noqa: E402


def _train(tmp_path, env_id, **overrides):
    """The shipped hyperparameters, but rollouts of 512 steps per env so 2,048 steps are 2 updates."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    hyperparams = tmp_path / "ppo.yml"
    hyperparams.write_text(yaml.safe_dump({env_id: {**ppo.load_hyperparams(ppo.HYPERPARAMS, env_id), "n_steps": 512}}))
    args = ppo.Args(
        env_id=env_id,
        hyperparams=hyperparams,
        total_timesteps=2048,
        n_envs=2,
        eval_freq=1024,
        eval_episodes=2,
        checkpoint_freq=1024,
        runs_dir=tmp_path,
        progress=False,
        **overrides,
    )
    return ppo.main(args)


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_train_save_reload_evaluate(tmp_path, env_id):
    run = _train(tmp_path, env_id, subproc=env_id == "MCA-LimitCycle-v0")
    normalised = bool(ppo.load_hyperparams(ppo.HYPERPARAMS, env_id).get("normalize", False))
    stats = ["model_vecnormalize.pkl"] if normalised else []
    for name in ("model.zip", *stats, "config.yaml", "evaluations.npz", "learning_curve.png", "timing.json"):
        assert (run / name).stat().st_size > 0, name
    assert (run / "model_vecnormalize.pkl").exists() == normalised
    checkpoints = [f"model_{steps}{suffix}" for steps in (1024, 2048) for suffix in (".zip", "_vecnormalize.pkl")]
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        name for name in checkpoints if normalised or name.endswith(".zip")
    ]
    assert any((run / "tb").rglob("events.out.tfevents.*"))
    policy = load_ppo(run / "model.zip")
    assert (policy.normalizer is not None) == normalised
    env = gym.make(env_id)
    for seed in range(3):
        record = run_episode(env, policy, seed=seed)
        assert record.metrics.steps > 0 and np.isfinite(record.metrics.path_length)


def test_the_same_seed_trains_the_same_weights(tmp_path):
    """Warm start (DART noise), PPO and the cloning term draw only from the seed: two runs agree bit for bit."""
    runs = [
        _train(
            tmp_path / name, "MCA-LimitCycle-v0", subproc=False, bc_steps=300, bc_epochs=1, bc_noise=0.2, bc_coef=0.5
        )
        for name in ("a", "b")
    ]
    first, second = (PPO.load(run / "model.zip", device="cpu").policy.state_dict() for run in runs)
    assert all(torch.equal(first[k], second[k]) for k in first)


def test_resume_from_a_checkpoint(tmp_path):
    first = _train(tmp_path / "a", "MCA-LimitCycle-Supervisor-v0", subproc=False)
    resumed = _train(
        tmp_path / "b", "MCA-LimitCycle-Supervisor-v0", subproc=False, resume=first / "checkpoints" / "model_1024.zip"
    )
    assert (resumed / "model.zip").exists()
    assert load_ppo(resumed / "model.zip").model.num_timesteps == 1024 + 2048


def test_warm_start_records_each_round(tmp_path):
    run = _train(tmp_path, "MCA-LimitCycle-Supervisor-v0", subproc=False, bc_steps=400, bc_epochs=2, dagger_rounds=1)
    rounds = yaml.safe_load((run / "config.yaml").read_text())["warm_start"]
    assert [(r["round"], r["driver"], r["transitions"]) for r in rounds] == [(0, "expert", 400), (1, "clone", 800)]
    assert all(np.isfinite(r["fit_loss"]) for r in rounds)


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


@pytest.mark.parametrize("coef", [-0.1, float("nan")])
def test_cloning_term_weight_must_be_a_number_at_least_zero(tmp_path, coef):
    with pytest.raises(SystemExit, match="--bc-coef must be"):
        _train(tmp_path, "MCA-LimitCycle-v0", subproc=False, bc_steps=100, bc_coef=coef)


@pytest.mark.parametrize(("weight", "bc_steps"), [(0.0, 100), (float("nan"), 100), (5.0, 0)])
def test_switch_weight_must_be_positive_and_needs_a_warm_start(tmp_path, weight, bc_steps):
    with pytest.raises(SystemExit, match="--bc-switch-weight"):
        _train(tmp_path, "MCA-LimitCycle-Supervisor-v0", subproc=False, bc_steps=bc_steps, bc_switch_weight=weight)


@pytest.mark.parametrize("flag", [{"bc_switch_weight": 5.0}, {"bc_fit_after_random": False}])
def test_switch_flags_are_refused_on_the_flat_task(tmp_path, flag):
    with pytest.raises(SystemExit, match="supervisor task only"):
        _train(tmp_path, "MCA-LimitCycle-v0", subproc=False, bc_steps=100, **flag)


def test_supervisor_dart_can_leave_out_pairs_whose_previous_controller_was_a_random_one():
    """With fit_after_random off, exactly the pairs whose observed previous controller is not the expert's go."""
    import mca_gym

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


def test_supervisor_switch_weight_marks_exactly_the_experts_own_switches():
    """Weight W goes to the pairs whose label differs from the controller the expert itself ran before."""
    import mca_gym

    env = gym.make("MCA-LimitCycle-Supervisor-v0")
    previous = mca_gym.observation_layout(env.unwrapped).slices["previous_mode"]
    data = imitation.Demonstrations()
    episodes, _, _ = imitation._roll_out(env, ExpertPolicy.for_env(env), None, True, 120, 5, data, switch_weight=8.0)
    assert episodes == 0
    switches = [i for i in range(1, len(data)) if data.labels[i] != data.labels[i - 1]]
    assert switches and [i for i, w in enumerate(data.weights) if w == 8.0] == switches
    assert all(int(np.argmax(data.observations[i][previous])) == data.labels[i - 1] for i in switches)
    _, _, weights = data.training_set()
    assert weights.mean() == pytest.approx(1.0)
    assert weights.max() / weights.min() == pytest.approx(8.0)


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


def test_dart_noise_must_be_a_probability_or_small_std():
    with pytest.raises(ValueError, match="noise"):
        imitation.warm_start(None, "MCA-LimitCycle-v0", steps=10, epochs=1, seed=0, noise=1.5)


def test_frozen_actor_trains_only_the_critic(tmp_path):
    run = _train(tmp_path, "MCA-LimitCycle-v0", subproc=False, critic_warmup_steps=10_000)
    first = PPO.load(run / "checkpoints" / "model_1024.zip").policy.state_dict()
    last = PPO.load(run / "model.zip").policy.state_dict()
    actor = [k for k in first if k.startswith(("action_net", "mlp_extractor.policy_net", "log_std"))]
    critic = [k for k in first if k.startswith(("value_net", "mlp_extractor.value_net"))]
    assert actor and all(torch.equal(first[k], last[k]) for k in actor)
    assert critic and not all(torch.equal(first[k], last[k]) for k in critic)


@pytest.mark.parametrize("flag", [{"dagger_rounds": 2}, {"bc_noise": 0.2}, {"bc_coef": 0.5}])
def test_dagger_dart_and_the_cloning_term_need_behaviour_cloning_steps(tmp_path, flag):
    with pytest.raises(SystemExit, match="needs --bc-steps"):
        _train(tmp_path, "MCA-LimitCycle-v0", subproc=False, **flag)


def test_missing_model_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="train one with"):
        load_ppo(tmp_path / "nope.zip")


def test_unknown_env_id_in_hyperparameters():
    with pytest.raises(SystemExit, match="no entry"):
        ppo.load_hyperparams(ppo.HYPERPARAMS, "CartPole-v1")


def test_zoo_linear_schedule():
    decay = ppo.schedule("lin_1e-4")
    assert decay(1.0) == pytest.approx(1e-4) and decay(0.25) == pytest.approx(2.5e-5) and decay(0.0) == 0.0
    assert ppo.schedule(0.2) == 0.2 and ppo.schedule("auto") == "auto"
