"""Train PPO over many seeds (and a grid of overrides) as Ray Tune trials; rliable statistics of the results.

    pip install torch==2.13.0 -e ".[train,sweep]"
    python -m train.sweep --seeds 0 1 2 3 --total-timesteps 100000 --out sweeps/flat
    python -m train.sweep --grid '{"learning_rate": ["lin_1e-4", "lin_3e-4"]}' --out sweeps/lr
    python -m train.sweep --address ray://head:10001 --seeds 0 1 2 3 4 5 6 7 --out /shared/sweeps/flat

Each trial is one ``train.ppo`` run (its own code, one torch thread) with seed ``s`` and one
point of ``--grid``, whose final model is then evaluated on the suite (``train.evaluate``'s
episodes: seeds 0 .. --eval-episodes - 1). Trials start from ``--recipe`` (or train.ppo's
defaults); grid keys are ``train.ppo`` options (``warm_start.steps``) or PPO hyperparameters
(``learning_rate``); ``--train-args`` sets options of every trial.

``--out`` holds ``trials/<trial>/`` (the run folder, ``hyperparams.yml`` with the trial's exact
recipe, ``result.json``), ``summary.json`` (one row per trial under ``trials``, and per grid
point the IQM and 95% stratified-bootstrap interval of each score over seeds, ``mca_gym.stats``),
``summary.md`` and ``profile.png`` (performance profile of success). Scores: success rate and
mean path ratio, and switches on the supervisor task.

A killed sweep resumes by running the same command again: Tune restores the experiment
(``Tuner.restore``), finished trials keep their ``result.json``, and an unfinished one continues
its run from the last checkpoint (``train.ppo --resume``).

Scaling out: ``--address`` connects to a running Ray cluster, whose scheduler places trials on any
node with ``--cpus-per-trial`` free CPUs; every node needs the project installed with the same
extras, and ``--out`` must be a path all nodes share (NFS, or a mounted bucket). Trials are
independent, so K machines of c CPUs run K c / cpus-per-trial of them at once.
``--backend sequential`` runs the same trials one after another in this process, without Ray.

Selection: the suite scores here are for reporting; to choose between grid points, use the
held-apart evaluations of each run (``evaluations.npz``), never the suite.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

import yaml
from mca_gym.train.cli import checked_env, json_object
from mca_gym.train.imitation import WarmStart
from mca_gym.train.ppo import HYPERPARAMS, MAX_SEED, Args, check_args, is_recipe, load_hyperparams, recipe_args
from mca_gym.train.sweep_summary import summarize

from mca_gym.cli import run
from mca_gym.io import atomic_write_json, atomic_write_text

SWEEP_SETS = {"env_id", "seed", "total_timesteps", "hyperparams", "runs_dir", "resume", "progress", "recipe"}
"""train.ppo options each trial takes from the sweep's flags."""
SCORES = {"success": "success_pct", "path_ratio": "path_ratio_mean", "switches": "switches_mean"}
"""Score name -> the suite summary's column (``train.evaluate``); success is reported as a rate in [0, 1]."""


@dataclass
class SweepArgs:
    """PPO seeds x grid of overrides as Ray Tune trials, each evaluated on the suite."""

    env_id: str | None = None
    """Registered env id of training and of the evaluation suite; default: the recipe's, else MCA-LimitCycle-v0."""
    recipe: str | None = None
    """A recipe of the hyperparameter file (ppo, ppo-supervisor) whose options and hyperparameters
    every trial starts from; default: train.ppo's defaults and the env id's hyperparameters."""
    hyperparams: Path = HYPERPARAMS
    """rl-zoo3-style YAML holding the recipe."""
    seeds: tuple[int, ...] = (0, 1, 2, 3)
    """Training seeds; every grid point runs each."""
    grid: str = "{}"
    """JSON object: option or hyperparameter -> list of values; trials run the full product."""
    train_args: str = "{}"
    """JSON object of train.ppo options set in every trial, e.g. '{"warm_start.steps": 20000}'."""
    total_timesteps: int | None = None
    """Environment steps per trial; default: the recipe's n_timesteps."""
    eval_episodes: int = 200
    """Suite episodes evaluating each final model (seeds 0 .. n-1)."""
    eval_env_kwargs: str = "{}"
    """gym.make kwargs of the evaluation suite as a JSON object; default: the env id's own suite,
    whatever the trials train on (e.g. '{"density": "dense"}' for the dense suite)."""
    out: Path = Path("sweeps/sweep")
    """Folder of the sweep: trial folders, Tune's state, summary.json, summary.md, profile.png."""
    address: str | None = None
    """Ray cluster to run on (e.g. ray://head:10001 or auto); default: a local Ray on this machine."""
    cpus_per_trial: float = 1.0
    """CPUs Tune reserves for each trial (one process, as many torch threads, and with 2 or more PPO's
    critic on a second thread: train.ppo --torch-threads, --critic-thread)."""
    max_concurrent: int = 0
    """Trials running at once (0: as many as the CPUs allow)."""
    backend: Literal["tune", "sequential"] = "tune"
    """Ray Tune trials, or the same trials one after another in this process (no Ray)."""
    bootstrap_reps: int = 2000
    """Stratified-bootstrap resamples for each confidence interval."""


@dataclass(frozen=True)
class Trial:
    """One training run of the sweep: a seed and one grid point."""

    name: str
    seed: int
    overrides: dict[str, Any] = field(default_factory=dict)


OPTIONS = {f.name for f in fields(Args)} - {"warm_start"} | {f"warm_start.{f.name}" for f in fields(WarmStart)}
"""train.ppo options a grid or --train-args may set (the warm start's as ``warm_start.<field>``)."""


def base_args(sweep: SweepArgs) -> Args:
    """The options every trial starts from: the recipe's, or train.ppo's defaults; on --env-id if given."""
    recipe = sweep.recipe is not None and is_recipe(yaml.safe_load(sweep.hyperparams.read_text()).get(sweep.recipe))
    base = recipe_args(sweep.hyperparams, sweep.recipe) if recipe else Args()
    return base if sweep.env_id is None else replace(base, env_id=sweep.env_id)


def env_id(sweep: SweepArgs) -> str:
    """The env id of the sweep: --env-id, else the recipe's, else train.ppo's default."""
    return base_args(sweep).env_id


def with_options(args: Args, options: dict[str, Any]) -> Args:
    """``args`` with train.ppo options set; ``warm_start.<field>`` keys set one field of the warm start."""
    warm = {k.split(".", 1)[1]: v for k, v in options.items() if k.startswith("warm_start.")}
    flat = {k: v for k, v in options.items() if not k.startswith("warm_start.")}
    return replace(args, **flat, warm_start=replace(args.warm_start, **warm))


def plan(args: SweepArgs) -> list[Trial]:
    """Every trial, checked before anything runs: unknown grid keys, empty lists and bad counts are refused."""
    if not args.seeds or len(set(args.seeds)) != len(args.seeds) or not all(0 <= s < MAX_SEED for s in args.seeds):
        raise ValueError(f"--seeds must be distinct integers in [0, {MAX_SEED}), got {list(args.seeds)}")
    if args.eval_episodes < 1 or (args.total_timesteps is not None and args.total_timesteps < 1):
        raise ValueError("--eval-episodes and --total-timesteps must be >= 1")
    if args.cpus_per_trial <= 0 or args.max_concurrent < 0 or args.bootstrap_reps < 1:
        raise ValueError("--cpus-per-trial must be > 0, --max-concurrent >= 0 and --bootstrap-reps >= 1")
    grid = json_object(args.grid, "--grid")
    try:  # the evaluation's env options are checked now, not after the first trial has trained
        checked_env(env_id(args), args.eval_env_kwargs, "--eval-env-kwargs").close()
    except SystemExit as err:
        raise ValueError(str(err)) from None
    hyperparameters = load_hyperparams(args.hyperparams, args.recipe or env_id(args))
    for key, values in grid.items():
        if key not in OPTIONS and key not in hyperparameters:
            raise ValueError(
                f"--grid key {key!r} is neither a train.ppo option nor a hyperparameter of the recipe "
                f"({sorted(hyperparameters)})"
            )
        if not isinstance(values, list) or not values:
            raise ValueError(f"--grid {key!r} must map to a non-empty list of values, got {values!r}")
    fixed = json_object(args.train_args, "--train-args")
    unknown = sorted(set(fixed) - OPTIONS)
    if unknown:
        raise ValueError(f"--train-args has unknown train.ppo options {unknown}")
    taken = sorted((set(fixed) | set(grid)) & SWEEP_SETS)
    if taken:
        raise ValueError(f"{taken} are set by the sweep itself (its own flags), not by --grid or --train-args")
    points = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())] or [{}]
    trials = []
    for index, point in enumerate(points):
        try:  # each grid point's options are checked as train.ppo checks them, before any trial runs
            check_args(_train_args(args, fixed, point, args.seeds[0], args.hyperparams, args.out))
        except (SystemExit, ValueError, TypeError) as err:
            raise ValueError(f"grid point {point}: {err}") from None
        for seed in args.seeds:
            label = "_".join(f"{k}={v}" for k, v in point.items()) or "recipe"
            trials.append(Trial(f"p{index:02d}_{label}_s{seed}".replace("/", "-"), seed, point))
    return trials


def _train_args(
    sweep: SweepArgs, fixed: dict[str, Any], overrides: dict[str, Any], seed: int, hyperparams: Path, folder: Path
) -> Args:
    """train.ppo's options for one trial: the base, --train-args, the grid point's options, and the sweep's own.

    A trial's torch threads are its CPUs: the machine's for trials one after another, else
    ``--cpus-per-trial`` (at least one); the critic's second thread is on where it has two or more.
    Neither changes the weights; the options given override both.
    """
    cpus = (os.cpu_count() or 1) if sweep.backend == "sequential" else max(1, int(sweep.cpus_per_trial))
    options = {
        "torch_threads": cpus,
        "critic_thread": cpus >= 2,
        **fixed,
        **{k: v for k, v in overrides.items() if k in OPTIONS},
    }
    return replace(
        with_options(base_args(sweep), options),
        seed=seed,
        total_timesteps=sweep.total_timesteps,
        hyperparams=hyperparams,
        recipe=None,  # the trial's hyperparameters are its own file's, by env id
        runs_dir=folder / "runs",
        progress=False,
    )


def run_trial(config: dict[str, Any]) -> dict[str, Any]:
    """Train and evaluate one trial (a Tune function trainable; also called directly). Idempotent.

    ``config``: ``trial`` (name, seed, overrides) and ``sweep`` (the SweepArgs as a dict). A trial
    with a ``result.json`` returns it; one with a checkpoint continues from it.
    """
    import torch
    from mca_gym.train import evaluate, ppo

    torch.set_num_threads(1)
    sweep = _sweep_args(config["sweep"])
    trial = Trial(**config["trial"])
    folder = sweep.out / "trials" / trial.name
    result_path = folder / "result.json"
    if result_path.is_file():
        return json.loads(result_path.read_text())
    folder.mkdir(parents=True, exist_ok=True)
    hyperparameters = load_hyperparams(sweep.hyperparams, sweep.recipe or env_id(sweep))
    hyperparameters.update({k: v for k, v in trial.overrides.items() if k not in OPTIONS})
    hyperparams = folder / "hyperparams.yml"
    atomic_write_text(hyperparams, yaml.safe_dump({env_id(sweep): hyperparameters}, sort_keys=False))
    train_args = _train_args(
        sweep, json_object(sweep.train_args, "--train-args"), trial.overrides, trial.seed, hyperparams, folder
    )
    started = time.time()
    runs = sorted((folder / "runs").glob("*")) if (folder / "runs").is_dir() else []
    resumable = [r for r in runs if list((r / "checkpoints").glob("model_*.zip")) or (r / "model.zip").is_file()]
    if resumable:
        run_folder = ppo.main(replace(train_args, resume=resumable[-1]))
    else:
        for stale in runs:  # killed before its first checkpoint: nothing to keep
            shutil.rmtree(stale)
        run_folder = ppo.main(train_args)
    trained = time.time() - started
    suite = evaluate.evaluate(
        evaluate.Args(
            policy=(f"ppo:{run_folder / 'model.zip'}",),
            env_id=env_id(sweep),
            episodes=sweep.eval_episodes,
            named=False,
            progress=False,
            env_kwargs=sweep.eval_env_kwargs,
        )
    )["suite"]
    row = next(iter(suite.values()))
    result = {
        "trial": trial.name,
        "seed": trial.seed,
        "overrides": trial.overrides,
        "run": str(run_folder),
        "train_seconds": round(trained, 1),
        "seconds": round(time.time() - started, 1),
        "success": row["success_pct"] / 100.0,
        **{name: row[column] for name, column in SCORES.items() if name != "success"},
        "suite": row,
    }
    atomic_write_json(result_path, result)
    return result


def _config(args: SweepArgs) -> dict[str, Any]:
    """The sweep's options as a trial's config carries them (absolute paths: a trial may run elsewhere)."""
    return {**asdict(args), "out": str(args.out.resolve()), "hyperparams": str(args.hyperparams.resolve())}


def _sweep_args(values: dict[str, Any]) -> SweepArgs:
    """SweepArgs back from ``asdict`` (as Tune's param space carries it)."""
    paths = {f.name for f in fields(SweepArgs) if f.type in ("Path", Path)}
    restored = {k: Path(v) if k in paths else v for k, v in values.items()}
    restored["seeds"] = tuple(restored["seeds"])
    return SweepArgs(**restored)


def tune_trial(config: dict[str, Any]) -> None:
    """:func:`run_trial` as a Tune function trainable: reports the trial's scores once."""
    from ray import tune

    result = run_trial(config)
    tune.report({k: result[k] for k in ("success", "path_ratio", "switches", "seconds")})


LEAN_RAY = {
    "RAY_enable_metrics_collection": "0",
    "RAY_task_events_report_interval_ms": "0",
    "RAY_event_stats": "0",
    "RAY_USAGE_STATS_ENABLED": "0",
    "TUNE_DISABLE_AUTO_CALLBACK_LOGGERS": "1",
}
"""Environment a local Ray and Tune start with, unless already set: no metrics, task events or usage
statistics, and of Tune's loggers only the JSON one (each trial writes its own result.json and
TensorBoard logs). These cost CPU that the trials need on a small machine; a cluster given by
--address keeps its own settings."""


def run_tune(args: SweepArgs, trials: list[Trial]) -> None:
    """Run the trials on Ray Tune (restoring the experiment in ``args.out`` if one is there).

    One actor per concurrent trial is reused by the next trial (``reuse_actors``), so torch and
    the project are imported once per actor, not once per trial.
    """
    for key, value in LEAN_RAY.items():
        os.environ.setdefault(key, value)
    import ray
    from ray import tune
    from ray.tune.logger import JsonLoggerCallback

    storage = args.out.resolve()
    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    try:
        trainable = tune.with_resources(tune_trial, {"cpu": args.cpus_per_trial})
        experiment = storage / "tune"
        if tune.Tuner.can_restore(experiment):
            tuner = tune.Tuner.restore(str(experiment), trainable, resume_errored=True, restart_errored=False)
        else:
            space = {
                "trial": tune.grid_search([{"name": t.name, "seed": t.seed, "overrides": t.overrides} for t in trials]),
                "sweep": _config(args),
            }
            tuner = tune.Tuner(
                trainable,
                param_space=space,
                tune_config=tune.TuneConfig(max_concurrent_trials=args.max_concurrent or None, reuse_actors=True),
                run_config=tune.RunConfig(
                    name="tune", storage_path=str(storage), verbose=1, callbacks=[JsonLoggerCallback()]
                ),
            )
        results = tuner.fit()
        failed = [r for r in results if r.error is not None]
        if failed:
            raise RuntimeError(f"{len(failed)} trial(s) failed; the first: {failed[0].error}")
    finally:
        ray.shutdown()


def main(args: SweepArgs) -> dict[str, Any]:
    """Plan, run (Tune or sequential) and summarise the sweep; returns the summary."""
    trials = plan(args)
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.time()
    if args.backend == "sequential":
        for trial in trials:
            run_trial(
                {
                    "trial": {"name": trial.name, "seed": trial.seed, "overrides": trial.overrides},
                    "sweep": _config(args),
                }
            )
    else:
        run_tune(args, trials)
    summary = summarize(args.out, [t.name for t in trials], env_id(args), args.eval_episodes, args.bootstrap_reps)
    print(json.dumps({"out": str(args.out), "trials": len(trials), "wall_seconds": round(time.time() - started, 1)}))
    return summary


def cli() -> None:
    """Console-script entry point."""
    run(main, SweepArgs)


if __name__ == "__main__":
    cli()
