"""PPO end to end on both tasks: train a few thousand steps, save, reload, evaluate 3 episodes."""

import dataclasses
import json
import os

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
import yaml  # noqa: E402
from mca_gym.baselines.ppo import load_ppo, observation_config, read_manifest  # noqa: E402
from mca_gym.train import ppo  # noqa: E402
from mca_gym.train.callbacks import Evaluation, FrozenActor, Milestone  # noqa: E402
from mca_gym.train.imitation import WarmStart  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor  # noqa: E402

from mca_gym.evaluation import run_episode  # noqa: E402


def _train(tmp_path, env_id, hyperparameters=None, **overrides):
    """The shipped hyperparameters (``hyperparameters`` replace single entries), but rollouts of 512
    steps per env so 2,048 steps are 2 updates."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    hyperparams = tmp_path / "ppo.yml"
    entry = {**ppo.load_hyperparams(ppo.HYPERPARAMS, env_id), "n_steps": 512, **(hyperparameters or {})}
    hyperparams.write_text(yaml.safe_dump({env_id: entry}))
    settings = {"total_timesteps": 2048, "n_envs": 2, "eval_freq": 1024, "eval_episodes": 2, "checkpoint_freq": 1024}
    args = ppo.Args(
        env_id=env_id, hyperparams=hyperparams, runs_dir=tmp_path, progress=False, **{**settings, **overrides}
    )
    return ppo.main(args)


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_train_save_reload_evaluate(tmp_path, env_id):
    run = _train(tmp_path, env_id, vec_env="subproc" if env_id == "MCA-LimitCycle-v0" else "batched")
    normalised = bool(ppo.load_hyperparams(ppo.HYPERPARAMS, env_id).get("normalize", False))
    for name in ("model.zip", "config.yaml", "evaluations.npz", "learning_curve.png", "timing.json"):
        assert (run / name).stat().st_size > 0, name
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["model_1024.zip"]  # taken between updates
    assert np.load(run / "evaluations.npz")["timesteps"].tolist() == [1024, 2048]  # no warm start: none at step 0
    assert not list(run.rglob("*.pkl")) and not list(run.rglob(".*.tmp"))  # one self-contained file per model
    environment = yaml.safe_load((run / "config.yaml").read_text())["environment"]  # what the bits depend on
    assert environment["packages"]["torch"] == torch.__version__ and environment["packages"]["numpy"] == np.__version__
    assert environment["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    manifest, statistics = read_manifest(run / "model.zip")
    assert manifest["normalized"] == normalised == (statistics is not None)
    assert manifest["num_timesteps"] == 2048 and manifest["env_id"] == env_id
    for saved in (manifest, read_manifest(run / "checkpoints" / "model_1024.zip")[0]):  # what the floats meant
        assert saved["observation"] == observation_config(gym.make(env_id))
    assert any((run / "tb").rglob("events.out.tfevents.*"))
    policy = load_ppo(run / "model.zip")
    assert (policy.normalizer is not None) == normalised
    env = gym.make(env_id)
    for seed in range(3):
        record = run_episode(env, policy, seed=seed)
        assert record.metrics.steps > 0 and np.isfinite(record.metrics.path_length)


def test_the_weights_do_not_depend_on_the_thread_count(tmp_path):
    """Warm start (DART noise), PPO and the cloning term draw only from the seed, and the networks are
    initialised on one thread: runs on 1, 2 and 3 torch threads (the warm start's fit on all of them,
    PPO on half beside the critic thread, and on all without it) agree bit for bit."""
    before = torch.get_num_threads()
    try:
        runs = [
            _train(
                tmp_path / f"{threads}-{critic}",
                "MCA-LimitCycle-v0",
                vec_env="dummy",
                warm_start=WarmStart(steps=300, epochs=1, noise=0.2, coef=0.5),
                torch_threads=threads,
                critic_thread=critic,
            )
            for threads, critic in ((1, True), (2, True), (3, False), (2, False))
        ]
    finally:
        torch.set_num_threads(before)
    models = [PPO.load(run / "model.zip", device="cpu") for run in runs]
    first, *others = (model.policy.state_dict() for model in models)
    for other in others:
        assert all(torch.equal(first[k], other[k]) for k in first)
    assert models[0].policy.optimizer.defaults["foreach"] is True  # train.ppo's Adam (ADAM_KWARGS)


def test_thread_counts_of_the_fit_and_of_ppo():
    assert ppo.thread_counts(ppo.Args(torch_threads=4)) == (4, 2)  # PPO's two networks: half each
    assert ppo.thread_counts(ppo.Args(torch_threads=1)) == (1, 1)
    assert ppo.thread_counts(ppo.Args(torch_threads=3, critic_thread=False)) == (3, 3)
    assert ppo.thread_counts(ppo.Args())[0] == (os.cpu_count() or 1)


def test_the_critic_thread_trains_the_weights_of_one_thread(tmp_path):
    """--critic-thread (the default) against SB3's own update, through the warm start, the critic-only
    warm-up (FrozenActor) and the cloning term: the same model to the bit."""
    warm = WarmStart(steps=300, epochs=1, noise=0.2, coef=0.5, critic_warmup_steps=1024)
    runs = [
        _train(tmp_path / str(flag), "MCA-LimitCycle-v0", warm_start=warm, critic_thread=flag) for flag in (False, True)
    ]
    first, second = (PPO.load(run / "model.zip", device="cpu").policy.state_dict() for run in runs)
    assert all(torch.equal(first[k], second[k]) for k in first)


def test_multi_tensor_adam_gives_the_for_loop_weights_to_the_bit():
    """train.ppo's Adam (ADAM_KWARGS) against torch's default on CPU: the flat recipe's tensor shapes,
    gradients over seven orders of magnitude, 200 steps at the recipe's and the warm start's rates."""
    from mca_gym.train.adam import ADAM_KWARGS

    shapes = [(256, 58), (256,), (256, 256), (256,), (2, 256), (2,), (1, 256), (1,), (2,), (17, 3)]
    rng = np.random.default_rng(0)
    start = [torch.tensor(rng.standard_normal(s), dtype=torch.float32) for s in shapes]
    for lr in (1e-4, 1e-3):
        params = {name: [torch.nn.Parameter(t.clone()) for t in start] for name in ("default", "train")}
        optimizers = {
            "default": torch.optim.Adam(params["default"], lr=lr, foreach=False),
            "train": torch.optim.Adam(params["train"], lr=lr, **ADAM_KWARGS),
        }
        for _ in range(200):
            grads = [
                torch.tensor(rng.standard_normal(s) * 10.0 ** rng.uniform(-6, 1), dtype=torch.float32) for s in shapes
            ]
            for name, optimizer in optimizers.items():
                for p, g in zip(params[name], grads, strict=True):
                    p.grad = g.clone()
                optimizer.step()
        assert all(torch.equal(a, b) for a, b in zip(params["default"], params["train"], strict=True))
        assert not all(torch.equal(a, b) for a, b in zip(start, params["train"], strict=True))  # it did train


@pytest.mark.parametrize(("make", "message"), [(None, "no such run folder"), ("mkdir", "not a train.ppo run folder")])
def test_resume_of_what_is_no_run_is_refused(tmp_path, make, message):
    target = tmp_path / "elsewhere"
    if make:
        target.mkdir()
    with pytest.raises(SystemExit, match=message):
        ppo.main(ppo.Args(resume=target, progress=False))


def test_resume_continues_the_run_to_its_total(tmp_path):
    first = _train(tmp_path, "MCA-LimitCycle-v0", vec_env="dummy", warm_start=WarmStart(steps=300, epochs=1, coef=0.5))
    (first / "model.zip").unlink()  # as if killed after the checkpoint at 1,024 steps
    history = np.load(first / "evaluations.npz")["timesteps"].tolist()
    resumed = ppo.main(ppo.Args(resume=first, progress=False))
    assert resumed == first  # the same folder, one history
    assert load_ppo(first / "model.zip").model.num_timesteps == 2048
    assert np.load(first / "evaluations.npz")["timesteps"].tolist() == history == [0, 1024, 2048]  # 0: the clone
    timing = yaml.safe_load((first / "timing.json").read_text())
    assert timing["resumed_at"] == 1024 and timing["steps"] == 1024


def test_a_milestone_an_evaluation_at_step_0_reaches_is_recorded_at_step_0(tmp_path):
    evaluator = type("Evaluated", (), {"evaluations_successes": [[True] * 19 + [False]]})()  # 95%
    milestone = Milestone(evaluator, tmp_path / "milestones.json", start=0.0)
    milestone.init_callback(type("Model", (), {"num_timesteps": 0, "get_env": lambda self: None})())
    milestone.on_training_start({}, {})
    assert json.loads((tmp_path / "milestones.json").read_text())["steps"] == 0


@pytest.mark.parametrize("num_envs", [1, 8])
def test_warm_start_records_each_round(tmp_path, num_envs):
    run = _train(
        tmp_path,
        "MCA-LimitCycle-Supervisor-v0",
        vec_env="dummy",
        warm_start=WarmStart(steps=400, epochs=2, dagger_rounds=1, num_envs=num_envs),
    )
    rounds = yaml.safe_load((run / "config.yaml").read_text())["warm_start"]
    assert [(r["round"], r["driver"], r["transitions"]) for r in rounds] == [(0, "expert", 400), (1, "clone", 800)]
    assert all(np.isfinite(r["fit_loss"]) for r in rounds)


def test_zero_timesteps_saves_the_clone_of_the_warm_start(tmp_path):
    runs = [
        _train(tmp_path / str(epochs), "MCA-LimitCycle-v0", vec_env="dummy", total_timesteps=0,
               warm_start=WarmStart(steps=300, epochs=epochs, noise=0.1))
        for epochs in (1, 3)
    ]  # fmt: skip
    manifest, statistics = read_manifest(runs[0] / "model.zip")
    assert manifest["num_timesteps"] == 0 and statistics is not None  # the clone, with its VecNormalize statistics
    assert not list((runs[0] / "checkpoints").glob("*.zip")) and not (runs[0] / "evaluations.npz").exists()
    assert json.loads((runs[0] / "timing.json").read_text())["steps"] == 0
    weights = [PPO.load(run / "model.zip", device="cpu").policy.state_dict() for run in runs]
    critic = [k for k in weights[0] if "value" in k]
    actor = [k for k in weights[0] if k.startswith(("mlp_extractor.policy_net", "action_net"))]
    assert critic and actor
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in critic)  # the same seed; cloning fits the actor only
    assert not all(torch.equal(weights[0][k], weights[1][k]) for k in actor)  # 1 epoch against 3


def test_zero_timesteps_without_a_warm_start_is_refused_before_a_run_folder_exists(tmp_path):
    with pytest.raises(SystemExit, match="trains nothing without a warm start"):
        _train(tmp_path / "runs", "MCA-LimitCycle-v0", vec_env="dummy", total_timesteps=0)
    with pytest.raises(SystemExit, match="must be >= 0"):
        _train(tmp_path / "runs", "MCA-LimitCycle-v0", vec_env="dummy", total_timesteps=-1)
    assert not any((tmp_path / "runs").glob("MCA-*"))


@pytest.mark.parametrize(("overrides", "message"), [({"n_envs": 0}, "--n-envs"), ({"seed": -1}, "--seed")])
def test_bad_counts_and_seeds_are_refused_before_a_run_folder_exists(tmp_path, overrides, message):
    with pytest.raises(SystemExit, match=message):
        _train(tmp_path / "runs", "MCA-LimitCycle-v0", vec_env="dummy", **overrides)
    assert not any((tmp_path / "runs").glob("MCA-*"))


@pytest.mark.parametrize("fields", [{"switch_weight": 5.0}, {"fit_after_random": False}, {"lag": 0.3}])
def test_switch_options_are_refused_on_the_flat_task_before_a_run_folder_exists(tmp_path, fields):
    with pytest.raises(SystemExit, match="supervisor task only"):
        _train(tmp_path / "runs", "MCA-LimitCycle-v0", vec_env="dummy", warm_start=WarmStart(steps=100, **fields))
    assert not any((tmp_path / "runs").glob("MCA-*"))


def _actor_and_critic(state, shared):
    actor_parts = ("action_net", "mlp_extractor.policy_net", "log_std", "pi_features_extractor")
    critic_parts = ("value_net", "mlp_extractor.value_net", "vf_features_extractor")
    if shared:
        actor_parts += ("features_extractor",)
    return [k for k in state if k.startswith(actor_parts)], [k for k in state if k.startswith(critic_parts)]


def test_frozen_actor_trains_only_the_critic(tmp_path):
    """After a run's critic warm-up, the actor's layers and log_std are those it started with."""
    # three updates: checkpoints after the first and the second (the last one runs at learning rate 0)
    run = _train(
        tmp_path,
        "MCA-LimitCycle-v0",
        vec_env="dummy",
        warm_start=WarmStart(critic_warmup_steps=10_000),
        total_timesteps=3072,
    )
    first = PPO.load(run / "checkpoints" / "model_1024.zip").policy.state_dict()
    last = PPO.load(run / "checkpoints" / "model_2048.zip").policy.state_dict()
    actor, critic = _actor_and_critic(first, shared=False)
    assert actor and all(torch.equal(first[k], last[k]) for k in actor)
    assert critic and not all(torch.equal(first[k], last[k]) for k in critic)


def test_a_run_that_ends_on_its_critic_warm_up_takes_its_last_cloning_steps(tmp_path):
    """The last update reaches the warm-up's end: the actor is released for that update's cloning steps
    (at a constant learning rate: the recipe's decays to 0 by the last update)."""
    run = _train(
        tmp_path,
        "MCA-LimitCycle-v0",
        {"learning_rate": 1e-4},
        vec_env="dummy",
        warm_start=WarmStart(steps=300, epochs=1, critic_warmup_steps=2048, coef=0.5),
    )
    before = PPO.load(run / "checkpoints" / "model_1024.zip").policy.state_dict()
    after = PPO.load(run / "model.zip").policy.state_dict()
    actor, _ = _actor_and_critic(after, shared=False)
    assert not all(torch.equal(before[k], after[k]) for k in actor)


class _LinearExtractor(BaseFeaturesExtractor):
    """A feature extractor with parameters (SB3's FlattenExtractor has none)."""

    def __init__(self, observation_space, features_dim: int = 8) -> None:
        super().__init__(observation_space, features_dim)
        self.linear = torch.nn.Linear(int(np.prod(observation_space.shape)), features_dim)

    def forward(self, observations):
        return torch.tanh(self.linear(observations))


@pytest.mark.parametrize("shared", [False, True], ids=["own-extractors", "shared-extractor"])
def test_frozen_actor_also_holds_the_actors_feature_extractor(shared):
    """The extractor the actor reads (its own, or the one it shares) stays; the critic's own trains."""
    env = gym.make("MCA-LimitCycle-v0")
    kwargs = {"net_arch": [16], "features_extractor_class": _LinearExtractor, "share_features_extractor": shared}
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu", policy_kwargs=kwargs)
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.learn(128, callback=FrozenActor(10_000))
    after = model.policy.state_dict()
    actor, critic = _actor_and_critic(before, shared)
    assert any(k.startswith(("pi_features_extractor", "features_extractor")) for k in actor)
    assert all(torch.equal(before[k], after[k]) for k in actor)
    assert critic and not all(torch.equal(before[k], after[k]) for k in critic)
    if not shared:  # the critic's own extractor trained
        assert not all(torch.equal(before[k], after[k]) for k in critic if k.startswith("vf_features_extractor"))


@pytest.mark.parametrize(
    ("hyperparameters", "match"),
    [
        ({"policy_kwargs": {"features_extractor_class": "Nope"}}, "must be a class, not the name 'Nope'"),
        ({"policy": "NopePolicy"}, "policy 'NopePolicy' is not one of"),
    ],
)
def test_a_policy_sb3_does_not_name_or_an_extractor_by_name_is_refused_before_a_run_folder_exists(
    tmp_path, hyperparameters, match
):
    with pytest.raises(SystemExit, match=match):
        _train(tmp_path / "runs", "MCA-LimitCycle-v0", hyperparameters=hyperparameters, vec_env="dummy")
    assert not any((tmp_path / "runs").glob("MCA-*"))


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


def test_evaluations_log_the_project_metrics_and_a_short_run_logs_one(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run = _train(tmp_path, "MCA-LimitCycle-Supervisor-v0", vec_env="dummy", eval_freq=10**6)
    assert np.load(run / "evaluations.npz")["timesteps"].tolist() == [
        2048
    ]  # shorter than the interval: once, at the end
    (events,) = (run / "tb").rglob("events.out.tfevents.*")
    tags = set(EventAccumulator(str(events)).Reload().Tags()["scalars"])
    expected = {"success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate", "spl", "min_clearance_mean"}
    assert {f"eval/{name}" for name in expected | {"switches_mean", "switches_per_obstacle_mean"}} <= tags
    assert {"rollout/success_rate", "rollout/collision_rate", "rollout/out_of_bounds_rate"} <= tags
    assert "eval/trajectories" in EventAccumulator(str(events)).Reload().Tags()["images"]


def _shipped_record(name):
    from pathlib import Path

    return yaml.safe_load((Path(ppo.__file__).parents[1] / "baselines/models" / f"{name}_config.yaml").read_text())


def _same_run(name, model):
    """Recipe ``name`` holds every option and hyperparameter the shipped ``model`` was trained with."""
    args, record = ppo.recipe_args(ppo.HYPERPARAMS, name), _shipped_record(model)
    saved = dict(record["args"])
    # where and how it ran, not what it trained (threads leave the weights as they are)
    ignored = {"hyperparams", "runs_dir", "recipe", "progress", "resume", "critic_thread", "torch_threads"}
    expected = {k: v for k, v in saved.items() if k not in ignored}
    # fields added since the model was trained are at their defaults, which keep the old behaviour
    expected["warm_start"] = {**dataclasses.asdict(WarmStart()), **expected["warm_start"]}
    got = {k: v for k, v in dataclasses.asdict(args).items() if k not in ignored}
    got["env_kwargs"], expected["env_kwargs"] = json.loads(got["env_kwargs"]), json.loads(expected["env_kwargs"])
    assert got == expected
    assert ppo.load_hyperparams(ppo.HYPERPARAMS, name) == record["hyperparams"]


def test_the_flat_recipe_is_the_shipped_flat_run():
    _same_run("ppo", "ppo_flat")


def test_the_supervisor_recipe_is_the_shipped_supervisor_run():
    _same_run("ppo-supervisor", "ppo_supervisor")


def test_flags_override_single_fields_of_a_recipe():
    import tyro

    default = ppo._recipe_default(["--recipe", "ppo", "--seed", "3"])
    args = tyro.cli(ppo.Args, default=default, args=["--recipe", "ppo", "--seed", "3", "--warm-start.noise", "0.1"])
    assert args.seed == 3 and args.warm_start.noise == 0.1
    assert args.warm_start.steps == 2_400_000 and args.recipe == "ppo" and args.vec_env == "batched"
    assert ppo._recipe_default(["--seed", "3"]) is None


def test_unknown_recipe_is_named_with_the_recipes_there_are():
    import re

    import yaml

    table = yaml.safe_load(ppo.HYPERPARAMS.read_text())
    recipes = sorted(k for k, v in table.items() if ppo.is_recipe(v))
    assert {"ppo", "ppo-supervisor", "ppo-default", "ppo-supervisor-default"} <= set(recipes)
    assert "MCA-LimitCycle-v0" not in recipes  # env ids' entries are hyperparameters, not recipes
    with pytest.raises(ValueError, match=r"no recipe 'nope'; recipes: " + re.escape(str(recipes)) + "$"):
        ppo.recipe_args(ppo.HYPERPARAMS, "nope")


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_an_evaluation_runs_the_single_envs_episodes_of_its_seeds(tmp_path, env_id):
    from mca_gym.baselines.ppo import PPOPolicy
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(ppo.make_vec_env(env_id, 2, 0, "batched", {}), norm_reward=False)
    model = PPO("MlpPolicy", venv, n_steps=64, seed=0, device="cpu")
    model.set_logger(Logger(None, []))
    venv.reset()
    for _ in range(50):  # statistics away from their start, so normalising matters
        venv.step(np.array([venv.action_space.sample() for _ in range(2)]))
    evaluator = Evaluation(env_id, {}, 123, tmp_path / "evaluations.npz", 1, 3, {}, worlds=2)
    evaluator.init_callback(model)
    records = evaluator.evaluate()
    policy = PPOPolicy(model, venv)
    alone = [run_episode(gym.make(env_id), policy, seed=123 + j) for j in range(3)]
    assert [r.metrics for r in records] == [r.metrics for r in alone]
    assert [r.episode_return for r in records] == pytest.approx([r.episode_return for r in alone], abs=1e-9)
    with np.load(tmp_path / "evaluations.npz") as history:
        assert history["successes"].tolist() == [[bool(r.metrics.success) for r in alone]]
        assert history["ep_lengths"].tolist() == [[r.metrics.steps for r in alone]]
    evaluator.close()
