"""RLlib PPO (new API stack) on the batched core: the learning curve and env-steps/s.

    pip install torch==2.13.0 -e ".[rllib]"
    python -m benchmarks.rllib_ppo                                  # 2 runners x 64 envs, 200k steps
    python -m benchmarks.rllib_ppo --timesteps 50000 --out runs/rllib

Each env runner is a process stepping one ``MCAVectorEnv`` (``mca_gym.rllib.ppo_config``); the
learner runs in the driver. Every iteration prints the env steps so far, the runners' recent
success, collision and out-of-bounds rates and mean return (RLlib's window of recent
episodes), and the env-steps/s of that iteration (sampling and learning, wall clock). With
``--out``, ``curve.json`` and ``curve.png`` are written there (atomically).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from mca_gym.io import atomic_write_json

CURVE_KEYS = ("success_rate", "collision_rate", "out_of_bounds_rate", "episode_return_mean", "episode_len_mean")
"""Entries of ``result["env_runners"]`` recorded per iteration (NaN before the first episode ends)."""


def train(args: argparse.Namespace) -> list[dict[str, float]]:
    """Rows of the learning curve, one per iteration, until ``args.timesteps`` env steps."""
    import ray

    from mca_gym.rllib import ppo_config

    ray.init(num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)
    config = ppo_config(
        args.env_id,
        num_env_runners=args.env_runners,
        num_envs_per_env_runner=args.envs_per_runner,
        seed=args.seed,
        train_batch_size=args.train_batch_size,
        minibatch_size=args.minibatch_size,
        num_epochs=args.num_epochs,
        lr=args.lr,
    )
    algo = config.build_algo()
    rows: list[dict[str, float]] = []
    steps, start = 0, time.perf_counter()
    try:
        while steps < args.timesteps:
            t0 = time.perf_counter()
            result = algo.train()
            runners = result["env_runners"]
            done = int(runners.get("num_env_steps_sampled_lifetime", steps))
            row = {
                "iteration": len(rows) + 1,
                "env_steps": done,
                "wall_s": round(time.perf_counter() - start, 2),
                "env_steps_per_s": round((done - steps) / (time.perf_counter() - t0), 1),
                **{k: float(runners.get(k, float("nan"))) for k in CURVE_KEYS},
            }
            steps = done
            rows.append(row)
            print(
                f"iter {row['iteration']:3d}  steps {done:7d}  success {row['success_rate']:.3f}  "
                f"collision {row['collision_rate']:.3f}  out {row['out_of_bounds_rate']:.3f}  "
                f"return {row['episode_return_mean']:8.2f}  {row['env_steps_per_s']:8.0f} env-steps/s",
                flush=True,
            )
    finally:
        algo.stop()
        ray.shutdown()
    return rows


def plot(rows: list[dict[str, float]], path: Path) -> None:
    """Success, collision and out-of-bounds rates against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    steps = [r["env_steps"] for r in rows]
    for key, label in (("success_rate", "success"), ("collision_rate", "collision"), ("out_of_bounds_rate", "out")):
        ax.plot(steps, [r[key] for r in rows], label=label)
    ax.set_xlabel("env steps")
    ax.set_ylabel("rate (recent training episodes)")
    ax.set_ylim(0, 1)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="MCA-LimitCycle-v0", help="registered env id")
    parser.add_argument("--env-runners", type=int, default=2, help="env runner processes")
    parser.add_argument("--envs-per-runner", type=int, default=64, help="worlds in each runner's vector env")
    parser.add_argument("--timesteps", type=int, default=200_000, help="env steps to train for")
    parser.add_argument("--train-batch-size", type=int, default=8192, help="env steps per PPO update")
    parser.add_argument("--minibatch-size", type=int, default=512, help="SGD minibatch size")
    parser.add_argument("--num-epochs", type=int, default=10, help="SGD passes over each batch")
    parser.add_argument("--lr", type=float, default=3e-4, help="Adam learning rate")
    parser.add_argument("--seed", type=int, default=0, help="RLlib seed (env runners and module init)")
    parser.add_argument("--num-cpus", type=int, default=None, help="CPUs Ray may use (default: all)")
    parser.add_argument("--out", type=Path, default=None, help="folder for curve.json and curve.png")
    args = parser.parse_args()
    rows = train(args)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(args.out / "curve.json", {"args": vars(args) | {"out": str(args.out)}, "rows": rows})
        plot(rows, args.out / "curve.png")


if __name__ == "__main__":
    main()
