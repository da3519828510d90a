"""The floor under PPO's env-steps/s on this machine: the recipe's networks' kernels alone.

    python -m benchmarks.update_floor                     # flat recipe, 256 worlds, 3 rounds
    python -m benchmarks.update_floor --batched-envs 64 --rounds 5

One PPO update of the recipe (``train/hyperparams/ppo.yml``: ``--rollout`` env-steps, its batch
size and epochs) is ``n_epochs * ceil(rollout / batch_size)`` minibatch steps. Each runs the
actor's and the critic's MLPs forward and backward on ``batch_size`` rows. This measures, per
update:

- ``kernels, one thread``: only those passes (SB3's own modules, loss = the outputs' sum), both
  networks on one thread: no PPO loss, no Adam step, no minibatch gathering;
- ``kernels, two threads``: the same, the critic's on a second thread, as
  ``mca_gym.train.parallel_ppo.ParallelCriticPPO`` runs it;
- ``update`` and ``rollout``: train.ppo's whole update (``ParallelCriticPPO.train``) and rollout
  collection (``--batched-envs`` worlds of the batched core), timed inside ``learn``.

A second table splits train.ppo's minibatch step: the actor's half (forward pass, PPO's loss,
backward pass) and Adam step on the calling thread, the critic's on the second (which also
gathers the next minibatch); the slower thread's share is the step's critical path.

``bound`` is ``rollout / (rollout time + kernels on two threads)``: the env-steps/s PPO would reach
if everything but the networks' passes and the rollout cost nothing. The matrix-product rows show
whether the two cores multiply faster together than one alone (their floating-point units may be
shared). torch runs one intra-op thread per Python thread, as train.ppo does on 2 cores.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import torch
from mca_gym.benchmarks.ppo_throughput import model_for, product_rate
from mca_gym.train.parallel_ppo import ParallelCriticPPO, SplitStep
from stable_baselines3 import PPO


def network_passes(model: PPO) -> tuple[Callable[[torch.Tensor], None], Callable[[torch.Tensor], None]]:
    """(actor's, critic's) forward and backward pass on a minibatch of observations, SB3's modules."""
    policy = model.policy

    def actor(obs: torch.Tensor) -> None:
        policy.action_net(policy.mlp_extractor.forward_actor(obs)).sum().backward()

    def critic(obs: torch.Tensor) -> None:
        policy.value_net(policy.mlp_extractor.forward_critic(obs)).sum().backward()

    return actor, critic


def kernels_time(model: PPO, steps: int, worker: ThreadPoolExecutor | None) -> float:
    """Seconds of ``steps`` minibatch passes of both networks; the critic's on ``worker`` if given."""
    actor, critic = network_passes(model)
    obs = torch.randn(model.batch_size, *model.observation_space.shape)
    start = time.perf_counter()
    for _ in range(steps):
        model.policy.zero_grad(set_to_none=True)
        if worker is None:
            actor(obs)
            critic(obs)
        else:
            done = worker.submit(critic, obs)
            actor(obs)
            done.result()
    return time.perf_counter() - start


_MISSING = object()


@contextlib.contextmanager
def timing(
    owner: Any, names: tuple[str, ...], spent: dict[str, float], label: Callable[[str, tuple], str] | None = None
) -> Iterator[dict[str, float]]:
    """Shadow ``owner``'s methods ``names`` (an object's or a class's) with ones adding their seconds to ``spent``.

    ``label(name, args)`` keys the time (default: the name). The methods are restored on exit.
    """
    saved = {name: vars(owner).get(name, _MISSING) for name in names}
    for name in names:
        method = getattr(owner, name)

        def run(*args: Any, _method: Callable = method, _name: str = name, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return _method(*args, **kwargs)
            finally:
                key = _name if label is None else label(_name, args)
                spent[key] = spent.get(key, 0.0) + time.perf_counter() - start

        setattr(owner, name, run)
    try:
        yield spent
    finally:
        for name, value in saved.items():
            if value is _MISSING:
                delattr(owner, name)
            else:
                setattr(owner, name, value)


def update_and_rollout(model: PPO, updates: int) -> tuple[float, float]:
    """Mean seconds of one ``train`` and of one rollout collection over ``updates`` updates of ``learn``."""
    with timing(model, ("train", "collect_rollouts"), {}) as spent:
        model.learn(updates * model.n_steps * model.n_envs)
    return spent["train"] / updates, spent["collect_rollouts"] / updates


PARTS = ("minibatch step", "actor half", "actor step", "critic half", "critic step")
"""What :func:`minibatch_parts` times: the whole step, and each half's passes and Adam step."""


def minibatch_parts(model: ParallelCriticPPO, updates: int) -> dict[str, float]:
    """Milliseconds per minibatch step of each of :data:`PARTS` in ``updates`` updates of train.ppo's ``train``.

    The calling thread runs the actor's half and step; the critic thread the critic's half, its
    step and the gathering of the next minibatch.
    """
    spent: dict[str, float] = {}
    halves = ("actor", "critic")
    model.learn(model.n_steps * model.n_envs)  # a full rollout buffer
    with (
        timing(model, ("_actor_half", "_critic_half", "train"), spent),
        timing(SplitStep, ("step",), spent, lambda _, args: f"{halves[args[1]]} step"),
    ):
        for _ in range(updates):
            model.train()
    steps = updates * model.n_epochs * math.ceil(model.n_steps * model.n_envs / model.batch_size)
    names = {"train": "minibatch step", "_actor_half": "actor half", "_critic_half": "critic half"}
    return {names.get(key, key): 1e3 * value / steps for key, value in spent.items()}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="MCA-LimitCycle-v0", help="registered env id (a key of ppo.yml)")
    parser.add_argument("--rollout", type=int, default=4096, help="env-steps per PPO update")
    parser.add_argument("--batched-envs", type=int, default=256, help="worlds of the batched core in the rollout")
    parser.add_argument("--updates", type=int, default=8, help="PPO updates timed per round")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of every measurement, back to back")
    args = parser.parse_args(argv)
    if min(args.rollout, args.batched_envs, args.updates, args.rounds) < 1:
        raise SystemExit("--rollout, --batched-envs, --updates and --rounds must be >= 1")
    return args


def main() -> None:
    args = parse_args()
    torch.set_num_threads(1)
    worker = ThreadPoolExecutor(max_workers=1)
    worker.submit(torch.set_num_threads, 1).result()
    model = model_for("batched", args.env_id, args.batched_envs, args.rollout, 0)
    steps = model.n_epochs * math.ceil(args.rollout / model.batch_size)
    print(
        f"PPO on {args.env_id}: {args.rollout} env-steps per update, {steps} minibatch steps of "
        f"{model.batch_size} rows, {args.batched_envs} worlds"
    )
    print("| round | matmul 256, one thread [GFLOP/s] | two threads at once, each | kernels, one thread [ms] "
          "| kernels, two threads [ms] | update [ms] | rollout [ms] | bound [env-steps/s] | measured |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for round_ in range(1, args.rounds + 1):
        alone, together = product_rate(256, 400), product_rate(256, 400, worker)
        one = kernels_time(model, steps, None) * 1e3
        two = kernels_time(model, steps, worker) * 1e3
        update, rollout = (1e3 * t for t in update_and_rollout(model, args.updates))
        bound, measured = (args.rollout / (rollout + t) * 1e3 for t in (two, update))
        print(
            f"| {round_} | {alone:.1f} | {together:.1f} | {one:.0f} | {two:.0f} | {update:.0f} | {rollout:.0f} "
            f"| {bound:,.0f} | {measured:,.0f} |",
            flush=True,
        )
    print(f"\ntrain.ppo's update, ms per minibatch step ({args.updates} updates per round):")
    print("| round | " + " | ".join(PARTS) + " |")
    print("|---|" + "---|" * len(PARTS))
    for round_ in range(1, args.rounds + 1):
        parts = minibatch_parts(model, args.updates)
        print(f"| {round_} | " + " | ".join(f"{parts[name]:.2f}" for name in PARTS) + " |", flush=True)
    model.get_env().close()
    worker.shutdown()


if __name__ == "__main__":
    main()
