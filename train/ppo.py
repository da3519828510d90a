"""Train PPO (stable-baselines3) on an mca-gym task.

    python -m train.ppo --recipe ppo                     # a shipped model's whole run
    python -m train.ppo --env-id MCA-LimitCycle-Supervisor-v0 --warm-start.steps 20000
    python -m train.ppo --resume runs/MCA-LimitCycle-v0__0__1765000000

Hyperparameters come from ``train/hyperparams/ppo.yml``: an env id's entry (rl-zoo3's format),
or with ``--recipe NAME`` a recipe's, whose options then become the defaults of every flag.
Each run writes ``runs/{env_id}__{seed}__{unix_time}/``: ``config.yaml`` (resolved
hyperparameters and arguments, package versions and CPU: ``train.runs.environment``),
``model.zip`` (final), ``checkpoints/model_{steps}.zip``,
TensorBoard logs in ``tb/``, the evaluation history ``evaluations.npz`` (held-apart seeds) and
``learning_curve.png`` (after a warm start, its first evaluation is at step 0: the clone PPO starts
from). ``milestones.json`` records the steps and wall time at which the
evaluation success rate first reached 95%. Every model file is one zip with its normalisation
statistics inside (``baselines.ppo.save_ppo``), and every file is written atomically.

``--resume RUN`` continues that run folder from its latest checkpoint to the run's total (or
``--total-timesteps``), with the run's own options, learning-rate schedule and evaluation
history (evaluations after the checkpoint are redone). A kill at any moment loses at most the
steps since the last checkpoint.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import torch
import yaml
from mca_gym.baselines.ppo import read_manifest
from mca_gym.train.adam import ADAM_KWARGS
from mca_gym.train.callbacks import Checkpoint, Evaluation, FrozenActor, Milestone, RolloutOutcomes, read_history
from mca_gym.train.cli import checked_env, parse_env_kwargs
from mca_gym.train.cloning import CloningRegulariser
from mca_gym.train.imitation import WarmStart, warm_start
from mca_gym.train.parallel_ppo import ParallelCriticPPO
from mca_gym.train.runs import (
    environment,
    learning_curve,
    load_demonstrations,
    open_run,
    save_demonstrations,
    save_run,
)
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

import mca_gym  # (registers the env ids)
from mca_gym.cli import run
from mca_gym.io import atomic_write_json, atomic_write_text

HYPERPARAMS = Path(__file__).parent / "hyperparams" / "ppo.yml"
SB3_POLICIES = ("MlpPolicy", "CnnPolicy", "MultiInputPolicy")
"""The policy names SB3's PPO knows."""
RECIPE_KEYS = {"options", "hyperparameters"}
"""The keys that make an entry of the hyperparameter file a recipe rather than an env id's."""
EVAL_SEED_OFFSET = 1_000_000
"""Evaluation episodes are seeds seed + EVAL_SEED_OFFSET onward (one per episode), apart from training's."""
MAX_SEED = 2**31
"""Seeds of a run lie below this, so every seed derived from one (envs, evaluations) fits numpy's 2**32."""
_PPO_KEYS = (
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "learning_rate",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
)


@dataclass
class Args:
    """PPO training on an mca-gym env."""

    env_id: str = "MCA-LimitCycle-v0"
    """Registered env id; also the key into the hyperparameter file."""
    total_timesteps: int | None = None
    """Environment steps of PPO; default: the file's n_timesteps. 0 with a warm start runs the warm
    start only: model.zip is then the cloned policy."""
    seed: int = 0
    """Seed of PPO, of the training envs (seed + i) and of the evaluation envs."""
    n_envs: int | None = None
    """Parallel envs; default: the file's n_envs."""
    vec_env: Literal["batched", "dummy", "subproc"] = "batched"
    """How the n_envs training envs run: the batched core in one process (mca_gym.make_sb3_vec_env),
    SB3's DummyVecEnv over gym.make envs, or SB3's SubprocVecEnv (one process per env)."""
    env_kwargs: str = "{}"
    """Extra gym.make kwargs as a JSON object, for training, warm start and evaluation envs alike,
    e.g. '{"config": {"reward": {"collision": -30}}}'."""
    hyperparams: Path = HYPERPARAMS
    """rl-zoo3-style YAML with an entry for env_id."""
    runs_dir: Path = Path("runs")
    """Parent folder of the run folder."""
    eval_freq: int = 20_000
    """Evaluate every this many total steps."""
    eval_episodes: int = 50
    """Episodes per evaluation (held-apart seeds)."""
    checkpoint_freq: int = 100_000
    """Checkpoint every this many total steps."""
    resume: Path | None = None
    """A run folder (or a checkpoint in it) to continue from its latest checkpoint, with the run's
    own options; only --total-timesteps, --progress, --device, --torch-threads and --critic-thread
    apply."""
    warm_start: WarmStart = field(default_factory=WarmStart)
    """Warm start from the MCA expert and the cloning term during PPO (off with steps 0)."""
    recipe: str | None = None
    """A named recipe of the hyperparameter file (e.g. ppo, ppo-supervisor): its options become
    the defaults, so flags override single fields, and its PPO hyperparameters are used."""
    progress: bool = True
    """Show a progress bar."""
    device: str = "cpu"
    """torch device."""
    torch_threads: int | None = None
    """CPU threads of torch (default: the CPU count) for the warm start's fit and, without
    --critic-thread, for PPO; with it, PPO's two networks take half each (at least one). The
    networks are initialised on one thread, so the weights do not depend on this number."""
    critic_thread: bool = True
    """Run the critic's forward and backward passes of each PPO minibatch on a second thread, beside
    the actor's (mca_gym.train.parallel_ppo): the same weights to the bit, faster where a second
    core is free."""


def is_recipe(entry: Any) -> bool:
    """Whether an entry of the hyperparameter file is a recipe (else an env id's hyperparameters)."""
    return isinstance(entry, dict) and RECIPE_KEYS <= set(entry)


def load_hyperparams(path: Path, name: str) -> dict[str, Any]:
    """PPO hyperparameters of an env id's entry (rl-zoo3's) or of a recipe's, in a zoo-style file."""
    table = yaml.safe_load(Path(path).read_text())
    if name not in table:
        raise SystemExit(f"{path} has no entry for {name!r}; entries: {sorted(table)}")
    entry = table[name]
    return dict(entry["hyperparameters"] if is_recipe(entry) else entry)


def policy_of(hp: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """SB3's ``policy`` and ``policy_kwargs`` of a hyperparameter entry, Adam's implementation added.

    ``ADAM_KWARGS`` (torch's multi-tensor Adam) unless the entry's ``optimizer_kwargs`` say otherwise.

    Raises:
        SystemExit: a policy SB3 does not name, or a feature extractor named by a string (SB3
            takes a class, which a YAML entry cannot hold).
    """
    policy = hp.get("policy", "MlpPolicy")
    if policy not in SB3_POLICIES:
        raise SystemExit(f"policy {policy!r} is not one of {list(SB3_POLICIES)}")
    kwargs = dict(hp.get("policy_kwargs") or {})
    name = kwargs.get("features_extractor_class")
    if isinstance(name, str):
        raise SystemExit(
            f"policy_kwargs.features_extractor_class must be a class, not the name {name!r}: "
            "give SB3's default (omit it) or pass a class from Python"
        )
    kwargs["optimizer_kwargs"] = {**ADAM_KWARGS, **kwargs.get("optimizer_kwargs", {})}
    return policy, kwargs


def recipe_args(path: Path, name: str) -> Args:
    """The options of recipe ``name`` in the hyperparameter file, as ``Args`` (the rest at their defaults).

    A recipe is an entry with ``options`` (``Args`` fields, ``warm_start`` as a mapping, ``env_kwargs``
    as a mapping or JSON) and ``hyperparameters`` (usually a YAML alias of its env id's entry).

    Raises:
        ValueError: no such recipe, or an option ``Args`` does not have.
    """
    table = yaml.safe_load(Path(path).read_text())
    recipes = sorted(k for k, v in table.items() if is_recipe(v))
    if name not in recipes:
        raise ValueError(f"{path} has no recipe {name!r}; recipes: {recipes}")
    options = dict(table[name]["options"])
    allowed = {f.name for f in fields(Args)} - {"recipe", "hyperparams", "resume"}
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ValueError(f"recipe {name!r} sets options train.ppo does not take from a recipe: {unknown}")
    if isinstance(options.get("env_kwargs"), dict):
        options["env_kwargs"] = json.dumps(options["env_kwargs"])
    warm = WarmStart(**options.pop("warm_start", {}))
    return replace(Args(), **options, warm_start=warm, recipe=name, hyperparams=Path(path))


def _recipe_default(argv: list[str]) -> Args | None:
    """The defaults a ``--recipe NAME`` on the command line gives (read before the other flags)."""
    import argparse

    peek = argparse.ArgumentParser(add_help=False)
    peek.add_argument("--recipe", default=None)
    peek.add_argument("--hyperparams", type=Path, default=HYPERPARAMS)
    known, _ = peek.parse_known_args(argv)
    return None if known.recipe is None else recipe_args(known.hyperparams, known.recipe)


def schedule(value: Any) -> Any:
    """rl-zoo3's ``lin_<x>``: a value decaying linearly from x to 0 over training; else the value."""
    if isinstance(value, str) and value.startswith("lin_"):
        initial = float(value[4:])
        return lambda progress_remaining: progress_remaining * initial
    return value


def make_vec_env(env_id: str, n_envs: int, seed: int, kind: str, env_kwargs: dict[str, Any]) -> VecEnv:
    """``n_envs`` envs seeded seed, seed + 1, ...: the batched core, or Monitor-wrapped gym.make envs."""
    if kind == "batched":
        return mca_gym.make_sb3_vec_env(env_id, n_envs, seed, env_kwargs)

    def factory(rank: int):
        def make() -> gym.Env:
            import mca_gym  # noqa: F401  (a subprocess worker registers the ids itself)

            env = Monitor(gym.make(env_id, **env_kwargs), info_keywords=("is_success",))
            env.reset(seed=seed + rank)
            return env

        return make

    cls = SubprocVecEnv if kind == "subproc" and n_envs > 1 else DummyVecEnv
    venv = cls([factory(i) for i in range(n_envs)])
    venv.seed(seed)
    return venv


def thread_counts(args: Args) -> tuple[int, int]:
    """The thread counts of torch for the warm start's fit and for PPO (:attr:`Args.torch_threads`)."""
    threads = args.torch_threads or os.cpu_count() or 1
    return threads, max(1, threads // 2) if args.critic_thread else threads


def check_args(args: Args) -> None:
    """Refuse option combinations that could not work, before anything is built or written."""
    if args.torch_threads is not None and args.torch_threads < 1:
        raise SystemExit(f"--torch-threads must be >= 1 (omit it for the CPU count), got {args.torch_threads}")
    for flag, value in (("--eval-freq", args.eval_freq), ("--eval-episodes", args.eval_episodes)):
        if value < 1:
            raise SystemExit(f"{flag} must be >= 1, got {value}")
    if args.checkpoint_freq < 1:
        raise SystemExit(f"--checkpoint-freq must be >= 1, got {args.checkpoint_freq}")
    if args.n_envs is not None and args.n_envs < 1:
        raise SystemExit(f"--n-envs must be >= 1 (omit it for the file's n_envs), got {args.n_envs}")
    if not 0 <= args.seed < MAX_SEED:
        raise SystemExit(f"--seed must be in [0, {MAX_SEED}), got {args.seed}")
    if args.total_timesteps is not None and args.total_timesteps < 0:
        raise SystemExit(f"--total-timesteps must be >= 0, got {args.total_timesteps}")
    if args.total_timesteps == 0 and not args.warm_start.steps and args.resume is None:
        raise SystemExit("--total-timesteps 0 trains nothing without a warm start; set --warm-start.steps")
    probe = checked_env(args.env_id, args.env_kwargs)  # checked completely before a run folder exists
    try:
        args.warm_start.check_task(isinstance(probe.action_space, gym.spaces.Discrete), args.env_id)
    except ValueError as err:
        raise SystemExit(str(err)) from None
    probe.close()


def main(args: Args) -> Path:
    """Train, or resume a run (``args.resume``); returns the run folder."""
    began = time.time()
    checkpoint = None
    if args.resume is not None:
        run, args, checkpoint = open_run(args)
    check_args(args)
    fit_threads, ppo_threads = thread_counts(args)
    torch.set_num_threads(1)  # the networks' orthogonal initialisation (a QR factorisation) depends on it
    hp = load_hyperparams(args.hyperparams, args.recipe or args.env_id)
    policy, policy_kwargs = policy_of(hp)  # refused here, before a run folder exists
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    n_envs = args.n_envs or int(hp.get("n_envs", 1))
    total = int(float(hp["n_timesteps"])) if args.total_timesteps is None else args.total_timesteps
    if checkpoint is None:
        run = args.runs_dir / f"{args.env_id}__{args.seed}__{int(time.time())}"
        run.mkdir(parents=True, exist_ok=False)
    venv = make_vec_env(args.env_id, n_envs, args.seed, args.vec_env, env_kwargs)
    algorithm = ParallelCriticPPO if args.critic_thread else PPO
    normalize = bool(hp.get("normalize", False))
    if checkpoint is not None:
        _, statistics = read_manifest(checkpoint)
        if normalize:
            statistics.set_venv(venv)
            venv = statistics
        model = algorithm.load(checkpoint, env=venv, device=args.device, tensorboard_log=str(run / "tb"))
    else:
        if normalize:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
        ppo_kwargs = {k: schedule(hp[k]) for k in _PPO_KEYS if k in hp}
        model = algorithm(
            policy,
            venv,
            seed=args.seed,
            device=args.device,
            verbose=0,
            tensorboard_log=str(run / "tb"),
            policy_kwargs=policy_kwargs,
            **ppo_kwargs,
        )
    regulariser = []
    demonstrations_path = run / "demonstrations.npz"
    if checkpoint is None:
        config = {
            "env_id": args.env_id,
            "hyperparams": hp,
            "args": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(args).items()},
            "n_envs": n_envs,
            "total_timesteps": total,
            "mca_gym": mca_gym.__version__,
            "environment": environment(),
        }
        torch.set_num_threads(fit_threads)
        if args.warm_start.steps:
            rounds, demonstrations = warm_start(model, args.env_id, args.warm_start, args.seed, env_kwargs)
            config["warm_start"] = [asdict(r) for r in rounds]
            config["warm_start_seconds"] = time.time() - began
            if args.warm_start.coef:  # kept with the run, so a resumed run keeps its cloning term
                save_demonstrations(demonstrations_path, demonstrations)
        atomic_write_text(run / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    if args.warm_start.coef:
        demonstrations = load_demonstrations(demonstrations_path)
        regulariser = [
            CloningRegulariser(
                demonstrations, args.warm_start.coef, args.warm_start.critic_warmup_steps, args.seed, fit_threads
            )
        ]
    torch.set_num_threads(ppo_threads)
    done = model.num_timesteps
    evaluator = Evaluation(  # sees observations through the training statistics, without updating them
        args.env_id,
        env_kwargs,
        args.seed + EVAL_SEED_OFFSET,
        run / "evaluations.npz",
        args.eval_freq,
        args.eval_episodes,
        read_history(run / "evaluations.npz", done),
        at_start=bool(args.warm_start.steps),  # what the warm start gave, on the learning curve's first point
    )
    callbacks = CallbackList(
        [
            evaluator,
            Milestone(evaluator, run / "milestones.json", began),
            Checkpoint(run / "checkpoints", args.checkpoint_freq, {"env_id": args.env_id}, last=done),
            FrozenActor(args.warm_start.critic_warmup_steps),
            RolloutOutcomes(),
            *regulariser,
        ]
    )
    started = time.time()
    if total > done:
        model.learn(
            total - done,
            callback=callbacks,
            progress_bar=args.progress,
            reset_num_timesteps=checkpoint is None,
            tb_log_name="PPO",
        )
    save_run(model, run, "model", args.env_id)
    steps = model.num_timesteps - done
    atomic_write_json(
        run / "timing.json",
        {
            "steps": steps,
            "wall_seconds": time.time() - started,
            "steps_per_second": steps / max(time.time() - started, 1e-9),
            "cpus": os.cpu_count(),
            "resumed_at": done if checkpoint is not None else None,
        },
    )
    if (run / "evaluations.npz").exists():
        learning_curve(run / "evaluations.npz", run / "learning_curve.png", f"PPO on {args.env_id}, seed {args.seed}")
    venv.close()
    evaluator.close()
    print(json.dumps({"run": str(run), "steps": model.num_timesteps, "seconds": round(time.time() - started, 1)}))
    return run


def cli() -> None:
    """Console-script entry point."""
    import sys

    try:
        default = _recipe_default(sys.argv[1:])
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    run(main, Args, default=default)


if __name__ == "__main__":
    cli()
