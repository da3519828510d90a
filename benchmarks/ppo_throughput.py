"""SB3 PPO env-steps/s on each vector-env kind, at the same rollout size per update.

    python -m benchmarks.ppo_throughput                    # flat task, 16,384 steps per kind
    python -m benchmarks.ppo_throughput --kinds batched dummy --steps 32768

Each kind trains the shipped recipe's PPO (``train/hyperparams/ppo.yml``) from scratch with
rollouts of ``--rollout`` env-steps per update: ``batched`` (``mca_gym.make_sb3_vec_env``) with
``--batched-envs`` worlds, ``dummy`` and ``subproc`` with the recipe's n_envs. torch runs ``--torch-threads`` threads
(train.ppo's default is one: a run is then bit-for-bit reproducible). Wall time covers ``learn`` only.
"""

from __future__ import annotations

import argparse
import time

import torch
from mca_gym.train.ppo import _PPO_KEYS, HYPERPARAMS, load_hyperparams, make_vec_env, schedule
from stable_baselines3 import PPO

import mca_gym  # noqa: F401


def rate(kind: str, env_id: str, n_envs: int, rollout: int, steps: int, seed: int) -> float:
    """Env-steps/s of PPO.learn over ``steps`` with ``n_envs`` envs of ``kind``."""
    hp = load_hyperparams(HYPERPARAMS, env_id)
    venv = make_vec_env(env_id, n_envs, seed, kind, {})
    kwargs = {k: schedule(hp[k]) for k in _PPO_KEYS if k in hp}
    kwargs["n_steps"] = rollout // n_envs
    model = PPO(
        hp.get("policy", "MlpPolicy"), venv, seed=seed, device="cpu", policy_kwargs=hp.get("policy_kwargs"), **kwargs
    )
    start = time.perf_counter()
    model.learn(steps)
    elapsed = time.perf_counter() - start
    venv.close()
    return model.num_timesteps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="MCA-LimitCycle-v0", help="registered env id (a key of ppo.yml)")
    parser.add_argument("--kinds", nargs="+", default=["batched", "dummy", "subproc"], help="vector-env kinds")
    parser.add_argument("--rollout", type=int, default=4096, help="env-steps per PPO update (all kinds alike)")
    parser.add_argument("--batched-envs", type=int, default=64, help="worlds of the batched core")
    parser.add_argument("--steps", type=int, default=16_384, help="env-steps of training per kind")
    parser.add_argument("--seed", type=int, default=0, help="seed of PPO and the envs")
    parser.add_argument("--torch-threads", type=int, default=1, help="CPU threads of torch (train.ppo --torch-threads)")
    args = parser.parse_args()
    if args.torch_threads < 1:
        raise SystemExit(f"--torch-threads must be >= 1, got {args.torch_threads}")
    torch.set_num_threads(args.torch_threads)
    recipe_envs = int(load_hyperparams(HYPERPARAMS, args.env_id).get("n_envs", 1))
    print(
        f"PPO on {args.env_id}: {args.steps} env-steps per kind, {args.rollout} env-steps per update, "
        f"{args.torch_threads} torch thread(s)"
    )
    print("| vec env | envs | env-steps/s |")
    print("|---|---|---|")
    for kind in args.kinds:
        n = args.batched_envs if kind == "batched" else recipe_envs
        print(f"| {kind} | {n} | {rate(kind, args.env_id, n, args.rollout, args.steps, args.seed):,.0f} |")


if __name__ == "__main__":
    main()
