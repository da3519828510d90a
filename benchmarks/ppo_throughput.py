"""SB3 PPO env-steps/s on each vector-env kind, at the same rollout size per update.

    python -m benchmarks.ppo_throughput                    # flat task, 16,384 steps per kind
    python -m benchmarks.ppo_throughput --kinds batched dummy --steps 32768
    python -m benchmarks.ppo_throughput --kinds batched --batched-envs 256 --adam for-loop foreach fused --rounds 3
    python -m benchmarks.ppo_throughput --kinds batched --batched-envs 256 --net-arch recipe 64,64 --rounds 3
    python -m benchmarks.ppo_throughput --kinds batched --batched-envs 256 --update sb3 parallel-critic --rounds 4

Each kind trains the shipped recipe's PPO (``train/hyperparams/ppo.yml``) from scratch with
rollouts of ``--rollout`` env-steps per update: ``batched`` (``mca_gym.make_sb3_vec_env``) with
``--batched-envs`` worlds, ``dummy`` and ``subproc`` with the recipe's n_envs. torch runs
``--torch-threads`` threads (with the critic thread, train.ppo gives PPO half its threads: one on
2 cores). Wall time covers ``learn`` only.

``--adam`` picks torch's Adam implementation: ``foreach`` (the multi-tensor one, what train.ppo
uses: ``mca_gym.train.adam.ADAM_KWARGS``), ``for-loop`` (torch's default on CPU and SB3's:
about ten small kernels per parameter tensor per step; on CPU the same weights as ``foreach`` to
the bit) or ``fused`` (``torch.optim.Adam(fused=True)``, SB3's
``policy_kwargs={"optimizer_kwargs": {"fused": True}}``: one kernel per step). Fused rounds
differently in the last bits (up to 3e-8 on the weights after 50 steps), so a recipe's bit-for-bit
reproduction holds with the implementations that share its arithmetic.

``--net-arch`` trains other hidden layers than the recipe's (``recipe``; the flat recipe's actor and
critic are two [256, 256] MLPs): ``64,64`` is SB3's default ``MlpPolicy``. The env side is the same,
so the ratio shows how much of the time is the network's.

``--update`` picks the update: ``sb3`` (SB3's ``PPO.train``) or ``parallel-critic``
(``mca_gym.train.parallel_ppo.ParallelCriticPPO``, what train.ppo uses: the critic's passes on a
second thread, each half's Adam step by ``mca_gym.train.adam.adam_step``, the same weights).
Each round measures every kind, implementation, network and update once, back to back, so their
ratios hold on a noisy machine. Each row also gives the GFLOP/s of 256 x 256 float32 matrix
products on one thread just before it (:func:`product_rate`): this machine's speed at that moment,
which moves the rates of all rows.
"""

from __future__ import annotations

import argparse
import itertools
import time
from concurrent.futures import ThreadPoolExecutor

import torch
from mca_gym.train.adam import ADAM_KWARGS
from mca_gym.train.parallel_ppo import ParallelCriticPPO
from mca_gym.train.ppo import _PPO_KEYS, HYPERPARAMS, load_hyperparams, make_vec_env, policy_of, schedule
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger

import mca_gym  # noqa: F401

ADAM = {"for-loop": {"foreach": False}, "foreach": ADAM_KWARGS, "fused": {"fused": True}}
"""Keyword arguments of ``torch.optim.Adam`` per ``--adam`` choice."""
UPDATES: dict[str, type[PPO]] = {"sb3": PPO, "parallel-critic": ParallelCriticPPO}
"""The PPO class per ``--update`` choice."""


def model_for(
    kind: str,
    env_id: str,
    n_envs: int,
    rollout: int,
    seed: int,
    adam: str = "foreach",
    net_arch: list[int] | None = None,
    update: str = "parallel-critic",
) -> PPO:
    """The recipe's PPO, as timed: ``n_envs`` envs of ``kind``, ``rollout`` env-steps per update.

    ``adam`` picks Adam's implementation (``ADAM``); ``net_arch`` replaces the recipe's hidden layers
    of actor and critic (None keeps them); ``update`` picks the PPO class (``UPDATES``).
    """
    hp = load_hyperparams(HYPERPARAMS, env_id)
    venv = make_vec_env(env_id, n_envs, seed, kind, {})
    kwargs = {k: schedule(hp[k]) for k in _PPO_KEYS if k in hp}
    kwargs["n_steps"] = rollout // n_envs
    policy, policy_kwargs = policy_of(hp)  # as train.ppo builds it; then Adam's implementation swapped
    others = {k: v for k, v in policy_kwargs["optimizer_kwargs"].items() if k not in ("foreach", "fused")}
    policy_kwargs["optimizer_kwargs"] = {**others, **ADAM[adam]}
    if net_arch is not None:
        policy_kwargs["net_arch"] = net_arch
    model = UPDATES[update](policy, venv, seed=seed, device="cpu", policy_kwargs=policy_kwargs, **kwargs)
    model.set_logger(Logger(folder=None, output_formats=[]))  # SB3's default makes a folder in the temp dir
    return model


def rate(model: PPO, steps: int) -> float:
    """Env-steps/s of ``model.learn`` over ``steps`` (``learn`` timed alone); closes the model's envs."""
    start = time.perf_counter()
    model.learn(steps)
    elapsed = time.perf_counter() - start
    model.get_env().close()
    return model.num_timesteps / elapsed


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line's options (``argv``, default ``sys.argv``); ``--net-arch`` as widths, None for the recipe's."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="MCA-LimitCycle-v0", help="registered env id (a key of ppo.yml)")
    parser.add_argument("--kinds", nargs="+", default=["batched", "dummy", "subproc"], help="vector-env kinds")
    parser.add_argument("--rollout", type=int, default=4096, help="env-steps per PPO update (all kinds alike)")
    parser.add_argument("--batched-envs", type=int, default=64, help="worlds of the batched core")
    parser.add_argument("--steps", type=int, default=16_384, help="env-steps of training per kind")
    parser.add_argument("--seed", type=int, default=0, help="seed of PPO and the envs")
    parser.add_argument("--torch-threads", type=int, default=1, help="CPU threads of torch (train.ppo --torch-threads)")
    parser.add_argument("--adam", nargs="+", default=["foreach"], choices=list(ADAM), help="Adam implementations")
    parser.add_argument(
        "--net-arch",
        nargs="+",
        default=[None],
        type=_net_arch,
        help="hidden layers of actor and critic, comma-separated (64,64), or 'recipe' for the recipe's",
    )
    parser.add_argument(
        "--update", nargs="+", default=["parallel-critic"], choices=list(UPDATES), help="PPO updates (classes)"
    )
    parser.add_argument(
        "--rounds", type=int, default=1, help="rounds over every kind, implementation, network and update"
    )
    args = parser.parse_args(argv)
    if args.torch_threads < 1 or args.rounds < 1:
        raise SystemExit(f"--torch-threads and --rounds must be >= 1, got {args.torch_threads} and {args.rounds}")
    return args


def product_rate(size: int, repeats: int, worker: ThreadPoolExecutor | None = None) -> float:
    """GFLOP/s of ``size`` x ``size`` float32 matrix products on this thread, with ``worker`` doing the same."""
    a, b = torch.randn(size, size), torch.randn(size, size)

    def run() -> float:
        start = time.perf_counter()
        for _ in range(repeats):
            a @ b
        return 2 * size**3 * repeats / (time.perf_counter() - start) / 1e9

    run()  # warm-up
    beside = worker.submit(run) if worker is not None else None
    rate = run()
    if beside is not None:
        beside.result()
    return rate


def main() -> None:
    args = parse_args()
    torch.set_num_threads(args.torch_threads)
    recipe = load_hyperparams(HYPERPARAMS, args.env_id)
    recipe_envs = int(recipe.get("n_envs", 1))
    recipe_arch = (recipe.get("policy_kwargs") or {}).get("net_arch")
    print(
        f"PPO on {args.env_id}: {args.steps} env-steps per kind, {args.rollout} env-steps per update, "
        f"{args.torch_threads} torch thread(s)"
    )
    print("| round | vec env | envs | Adam | hidden layers | update | env-steps/s | matmul 256 before [GFLOP/s] |")
    print("|---|---|---|---|---|---|---|---|")
    for round_ in range(1, args.rounds + 1):
        for kind in args.kinds:
            n = args.batched_envs if kind == "batched" else recipe_envs
            for adam in args.adam:
                for arch, update in itertools.product(args.net_arch, args.update):
                    model = model_for(kind, args.env_id, n, args.rollout, args.seed, adam, arch, update)
                    speed = product_rate(256, 400)  # this machine's arithmetic just before the row
                    value = rate(model, args.steps)
                    shown = recipe_arch if arch is None else arch
                    print(
                        f"| {round_} | {kind} | {n} | {adam} | {shown} | {update} | {value:,.0f} | {speed:.1f} |",
                        flush=True,
                    )


def _net_arch(text: str) -> list[int] | None:
    """``--net-arch`` value: None for ``recipe``, else the comma-separated layer widths (each >= 1)."""
    if text == "recipe":
        return None
    try:
        widths = [int(w) for w in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'recipe' or widths like 64,64, got {text!r}") from None
    if not widths or min(widths) < 1:
        raise argparse.ArgumentTypeError(f"layer widths must be >= 1, got {text!r}")
    return widths


if __name__ == "__main__":
    main()
