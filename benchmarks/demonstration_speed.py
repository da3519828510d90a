"""Warm-start demonstrations per second: one ``gym.make`` env, N worlds of the batched core, P processes.

    python -m benchmarks.demonstration_speed                      # the shipped recipe's env, 1 and 64 worlds
    python -m benchmarks.demonstration_speed --num-envs 1 16 64 256 --pairs 60000
    python -m benchmarks.demonstration_speed --recipe ppo-broad-glc-teacher --num-envs 64 --processes 1 2

Drives the recipe's teacher (``WarmStart.teacher``; ``--teacher`` overrides it) with the recipe's
DART noise and labels every state, as the warm start of ``train.ppo --recipe RECIPE`` does in
``WarmStart.num_envs`` worlds and ``WarmStart.processes`` processes, and times the collection alone
(no fitting; with more than one process, their start-up included). Every configuration is measured
``--rounds`` times, alternating, after an untimed warm-up.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

import numpy as np
from mca_gym.train import imitation, rollouts
from mca_gym.train.cli import parse_env_kwargs
from mca_gym.train.ppo import HYPERPARAMS, recipe_args

import mca_gym  # noqa: F401


def pairs_per_second(env_id: str, env_kwargs: dict, config: imitation.WarmStart, seed: int) -> float:
    """Labelled pairs per second of one collection of ``config.steps`` pairs as ``config`` drives them."""
    data = rollouts.Demonstrations()
    if config.processes > 1:
        start = time.perf_counter()
        rollouts.roll_out_in_processes(env_id, env_kwargs, config, seed, seed, data)
        return config.steps / (time.perf_counter() - start)
    env, roll_out, supervisor, teacher, perturbation = rollouts.teaching(
        env_id, config, env_kwargs, np.random.default_rng(seed)
    )
    start = time.perf_counter()
    roll_out(env, teacher, None, supervisor, config.steps, seed, data, perturbation, config)
    return config.steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--recipe", default="ppo", help="recipe whose env id, env kwargs, teacher and noise are used")
    parser.add_argument(
        "--teacher",
        help=f"teacher instead of the recipe's: one of {', '.join(imitation.TEACHERS)}, or NAME-margin:M "
        "(the expert variant NAME at a safety margin M [m])",
    )
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1, 64], help="worlds driven at once")
    parser.add_argument("--processes", type=int, nargs="+", default=[1], help="processes driving worlds at once")
    parser.add_argument("--pairs", type=int, default=30_000, help="labelled pairs per measurement")
    parser.add_argument("--rounds", type=int, default=3, help="measurements per configuration, alternating")
    parser.add_argument("--seed", type=int, default=500_000, help="first episode seed and the noise's seed")
    args = parser.parse_args()
    if args.teacher is not None and not imitation.is_teacher(args.teacher):
        parser.error(
            f"--teacher: {args.teacher!r} cannot teach; use one of {', '.join(imitation.TEACHERS)} "
            "or NAME-margin:M for an expert variant NAME"
        )
    recipe = recipe_args(HYPERPARAMS, args.recipe)
    kwargs = parse_env_kwargs(recipe.env_kwargs)
    teacher = args.teacher or recipe.warm_start.teacher
    noise = recipe.warm_start.noise
    sizes = list(itertools.product(args.num_envs, args.processes))
    configs = {
        (n, p): imitation.WarmStart(steps=args.pairs, noise=noise, num_envs=n, processes=p, teacher=teacher)
        for n, p in sizes
    }
    for n in args.num_envs:  # untimed: the compiled kernels load on first use
        warm = imitation.WarmStart(steps=1000, noise=noise, num_envs=n, teacher=teacher)
        pairs_per_second(recipe.env_id, kwargs, warm, args.seed)
    rates: dict[tuple[int, int], list[float]] = {size: [] for size in sizes}
    for _ in range(args.rounds):
        for size in sizes:
            rates[size].append(pairs_per_second(recipe.env_id, kwargs, configs[size], args.seed))
    base = statistics.median(rates[sizes[0]])
    print(
        f"recipe {args.recipe}: {recipe.env_id}, teacher {teacher}, DART noise {noise}, {args.pairs} pairs, "
        f"median of {args.rounds}"
    )
    print(f"| worlds | processes | pairs/s | x {sizes[0][0]} world(s) in {sizes[0][1]} process(es) |")
    print("|---|---|---|---|")
    for size in sizes:
        rate = statistics.median(rates[size])
        print(f"| {size[0]} | {size[1]} | {rate:,.0f} | {rate / base:.1f} |")


if __name__ == "__main__":
    main()
