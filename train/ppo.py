"""Train PPO (stable-baselines3) on an mca-gym task.

    python -m train.ppo --env-id MCA-LimitCycle-v0 --total-timesteps 1000000 --seed 0
    python -m train.ppo --env-id MCA-LimitCycle-Supervisor-v0 --bc-steps 20000
    python -m train.ppo --resume runs/MCA-LimitCycle-v0__0__1765000000

Hyperparameters come from ``train/hyperparams/ppo.yml`` (rl-zoo3 format, keyed by env id).
Each run writes ``runs/{env_id}__{seed}__{unix_time}/``: ``config.yaml`` (resolved
hyperparameters and arguments), ``model.zip`` (final), ``checkpoints/model_{steps}.zip``,
TensorBoard logs in ``tb/``, the evaluation history ``evaluations.npz`` (held-apart seeds) and
``learning_curve.png``. ``milestones.json`` records the steps and wall time at which the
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
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import torch
import yaml
from mca_gym.baselines.ppo import read_manifest
from mca_gym.train.callbacks import Checkpoint, Evaluation, FrozenActor, Milestone, RolloutOutcomes, read_history
from mca_gym.train.cli import parse_env_kwargs, run
from mca_gym.train.imitation import CloningRegulariser, warm_start
from mca_gym.train.runs import load_demonstrations, open_run, save_demonstrations, save_run
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

import mca_gym  # (registers the env ids)
from mca_gym.io import atomic_write_json, atomic_write_text

HYPERPARAMS = Path(__file__).parent / "hyperparams" / "ppo.yml"
EVAL_SEED_OFFSET = 1_000_000
"""Evaluation episodes use seeds from here on, apart from training's."""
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
    """Environment steps; default: the file's n_timesteps."""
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
    own options; only --total-timesteps, --progress and --device apply."""
    bc_steps: int = 0
    """Expert transitions for a behaviour-cloning warm start of the actor (0: none)."""
    bc_epochs: int = 20
    """Epochs of behaviour cloning over those transitions (and over the aggregate after each DAgger round)."""
    bc_noise: float = 0.0
    """DART noise while the expert demonstrates: action std (flat task) or the probability that a random
    controller runs (supervisor task); the labels stay the expert's clean choices."""
    bc_coef: float = 0.0
    """Weight of a cloning term on the warm start's demonstrations kept during PPO (needs bc_steps;
    0: none). See ``train.imitation.CloningRegulariser``."""
    bc_fit_after_random: bool = True
    """Supervisor task with --bc-noise: also fit the pair right after a random controller ran (its
    observation shows that controller as the previous one). Off: those pairs are left out."""
    bc_switch_weight: float = 1.0
    """Supervisor task: weight in the cloning loss of the demonstrations where the expert switches
    controller and of each episode's first one."""
    bc_lag: float = 0.0
    """Supervisor task: probability that, where the demonstrating expert switches controller, the
    previous controller runs one more step (repeated, so lags are geometric). The pair after a
    lag shows the old controller with the expert's switch as the label (weight 1): a late
    switch, the clone's own error, and its correction."""
    bc_wrong_side: float = 0.0
    """Supervisor task: probability that, where the demonstrating expert enters an avoidance, the
    other side runs instead (kept on with probability --bc-lag per step). The pair after shows
    the wrong side with the expert's side as the label (weight 1): the clone's other error."""
    bc_side_weight: float = 0.0
    """Supervisor task: weight of a side pair added wherever the demonstrating expert holds an
    avoidance: the observation with the previous controller shown as attraction, fitted only on
    the side given avoidance (0: none). See ``train.imitation``."""
    dagger_rounds: int = 0
    """DAgger rounds after cloning: the clone drives bc_steps steps, the expert labels them (needs bc_steps)."""
    critic_warmup_steps: int = 0
    """First PPO steps that train only the value function, so a cloned actor is not moved by advantages
    from an untrained critic."""
    progress: bool = True
    """Show a progress bar."""
    device: str = "cpu"
    """torch device."""
    torch_threads: int = 1
    """CPU threads of torch in this process. With more than one, the order of floating-point sums
    follows the machine's load, so the same seed gives different weights on a busy machine; one
    thread keeps a run bit-for-bit reproducible (the envs run in their own processes anyway)."""


def load_hyperparams(path: Path, env_id: str) -> dict[str, Any]:
    """The env's entry of a zoo-style hyperparameter file (YAML anchors resolved)."""
    table = yaml.safe_load(Path(path).read_text())
    if env_id not in table:
        raise SystemExit(f"{path} has no entry for {env_id!r}; entries: {sorted(table)}")
    return dict(table[env_id])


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


def learning_curve(evaluations: Path, out: Path, title: str) -> None:
    """Mean evaluation return and success rate against steps."""
    from mca_gym.figures import pyplot, save_figure

    data = np.load(evaluations)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    steps = data["timesteps"]
    ax.plot(steps, data["results"].mean(axis=1), "o-", color="tab:blue", label="mean return")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("return", color="tab:blue")
    if "successes" in data and len(data["successes"]):
        twin = ax.twinx()
        twin.plot(steps, 100 * data["successes"].mean(axis=1), "s-", color="tab:green", label="success %")
        twin.set_ylabel("success %", color="tab:green")
        twin.set_ylim(0, 105)  # headroom, so a curve at 100% is not drawn on the frame
    ax.set_title(title)
    fig.tight_layout()
    save_figure(fig, out)


def check_args(args: Args) -> None:
    """Refuse option combinations that could not work, before anything is built or written."""
    if args.torch_threads < 1:
        raise SystemExit(f"--torch-threads must be >= 1, got {args.torch_threads}")
    if args.dagger_rounds and not args.bc_steps:
        raise SystemExit("--dagger-rounds needs --bc-steps (the transitions per round)")
    if args.bc_noise and not args.bc_steps:
        raise SystemExit("--bc-noise needs --bc-steps (the noise perturbs the expert's demonstrations)")
    if args.bc_coef < 0 or not np.isfinite(args.bc_coef):
        raise SystemExit(f"--bc-coef must be a number >= 0, got {args.bc_coef}")
    if not (np.isfinite(args.bc_switch_weight) and args.bc_switch_weight > 0):
        raise SystemExit(f"--bc-switch-weight must be a positive number, got {args.bc_switch_weight}")
    if args.bc_switch_weight != 1.0 and not args.bc_steps:
        raise SystemExit("--bc-switch-weight needs --bc-steps (it weighs the warm start's demonstrations)")
    if args.bc_coef and not args.bc_steps:
        raise SystemExit("--bc-coef needs --bc-steps (it keeps the warm start's demonstrations)")
    for flag, value in (("--eval-freq", args.eval_freq), ("--eval-episodes", args.eval_episodes)):
        if value < 1:
            raise SystemExit(f"{flag} must be >= 1, got {value}")
    if args.checkpoint_freq < 1:
        raise SystemExit(f"--checkpoint-freq must be >= 1, got {args.checkpoint_freq}")
    if not 0.0 <= args.bc_lag < 1.0:  # a lag of 1 would never let the expert switch
        raise SystemExit(f"--bc-lag must be a probability in [0, 1), got {args.bc_lag}")
    if not 0.0 <= args.bc_wrong_side <= 1.0:
        raise SystemExit(f"--bc-wrong-side must be a probability in [0, 1], got {args.bc_wrong_side}")
    if not (np.isfinite(args.bc_side_weight) and args.bc_side_weight >= 0.0):
        raise SystemExit(f"--bc-side-weight must be a number >= 0, got {args.bc_side_weight}")
    for flag, value in (
        ("--bc-lag", args.bc_lag),
        ("--bc-wrong-side", args.bc_wrong_side),
        ("--bc-side-weight", args.bc_side_weight),
    ):
        if value and not args.bc_steps:
            raise SystemExit(f"{flag} needs --bc-steps (it acts on the warm start's demonstrations)")
    try:  # the env options are checked completely (mca_gym.validation) before a run folder exists
        probe = gym.make(args.env_id, **parse_env_kwargs(args.env_kwargs))
    except (ValueError, TypeError, gym.error.Error) as err:
        raise SystemExit(f"--env-id {args.env_id} with --env-kwargs {args.env_kwargs}: {err}") from None
    supervisor_only = (
        args.bc_switch_weight != 1.0
        or not args.bc_fit_after_random
        or args.bc_lag
        or args.bc_wrong_side
        or args.bc_side_weight
    )
    if supervisor_only and not isinstance(probe.action_space, gym.spaces.Discrete):
        raise SystemExit(
            "--bc-switch-weight, --no-bc-fit-after-random, --bc-lag, --bc-wrong-side and --bc-side-weight act "
            "on controller switches and sides, so they apply "
            f"to the supervisor task only; {args.env_id} has action space {probe.action_space}"
        )
    probe.close()


def main(args: Args) -> Path:
    """Train, or resume a run (``args.resume``); returns the run folder."""
    began = time.time()
    checkpoint = None
    if args.resume is not None:
        run, args, checkpoint = open_run(args)
    check_args(args)
    torch.set_num_threads(args.torch_threads)
    hp = load_hyperparams(args.hyperparams, args.env_id)
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    n_envs = args.n_envs or int(hp.get("n_envs", 1))
    total = args.total_timesteps or int(float(hp["n_timesteps"]))
    if checkpoint is None:
        run = args.runs_dir / f"{args.env_id}__{args.seed}__{int(time.time())}"
        run.mkdir(parents=True, exist_ok=False)
    venv = make_vec_env(args.env_id, n_envs, args.seed, args.vec_env, env_kwargs)
    eval_env = make_vec_env(args.env_id, 1, args.seed + EVAL_SEED_OFFSET, "dummy", env_kwargs)
    normalize = bool(hp.get("normalize", False))
    if checkpoint is not None:
        _, statistics = read_manifest(checkpoint)
        if normalize:
            statistics.set_venv(venv)
            venv = statistics
        model = PPO.load(checkpoint, env=venv, device=args.device, tensorboard_log=str(run / "tb"))
    else:
        if normalize:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
        ppo_kwargs = {k: schedule(hp[k]) for k in _PPO_KEYS if k in hp}
        model = PPO(
            hp.get("policy", "MlpPolicy"),
            venv,
            seed=args.seed,
            device=args.device,
            verbose=0,
            tensorboard_log=str(run / "tb"),
            policy_kwargs=hp.get("policy_kwargs"),
            **ppo_kwargs,
        )
    if normalize:  # evaluation shares the training statistics, without updating them
        eval_env = VecNormalize(eval_env, norm_obs=True, norm_reward=False, training=False)
        eval_env.obs_rms = model.get_env().obs_rms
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
        }
        if args.bc_steps:
            rounds, demonstrations = warm_start(
                model,
                args.env_id,
                args.bc_steps,
                args.bc_epochs,
                args.seed,
                args.dagger_rounds,
                env_kwargs,
                args.bc_noise,
                args.bc_fit_after_random,
                args.bc_switch_weight,
                args.bc_lag,
                args.bc_wrong_side,
                args.bc_side_weight,
            )
            config["warm_start"] = [asdict(r) for r in rounds]
            config["warm_start_seconds"] = time.time() - began
            if args.bc_coef:  # kept with the run, so a resumed run keeps its cloning term
                save_demonstrations(demonstrations_path, demonstrations)
        atomic_write_text(run / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    if args.bc_coef:
        demonstrations = load_demonstrations(demonstrations_path)
        regulariser = [CloningRegulariser(demonstrations, args.bc_coef, args.critic_warmup_steps, args.seed)]
    done = model.num_timesteps
    evaluator = Evaluation(
        eval_env,
        run / "evaluations.npz",
        args.eval_freq,
        args.eval_episodes,
        read_history(run / "evaluations.npz", done),
    )
    callbacks = CallbackList(
        [
            evaluator,
            Milestone(evaluator, run / "milestones.json", began),
            Checkpoint(run / "checkpoints", args.checkpoint_freq, {"env_id": args.env_id}, last=done),
            FrozenActor(args.critic_warmup_steps),
            RolloutOutcomes(),
            *regulariser,
        ]
    )
    started = time.time()
    if total > done:
        with warnings.catch_warnings():
            # Without VecNormalize, SB3 warns that the training envs and the evaluation env differ
            # in type; that matters only for syncing normalisation statistics, which the
            # evaluation env here shares by reference when there are any.
            warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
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
    eval_env.close()
    print(json.dumps({"run": str(run), "steps": model.num_timesteps, "seconds": round(time.time() - started, 1)}))
    return run


def cli() -> None:
    """Console-script entry point."""
    run(main, Args)


if __name__ == "__main__":
    cli()
