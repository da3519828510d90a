"""Driving demonstrations: a teacher (or the clone) drives, the teacher labels every state.

:func:`roll_out` drives one ``gym.make`` env, :func:`roll_out_worlds` the N worlds of a batched
vector env; both record (observation, label, weight) pairs into :class:`Demonstrations`. What
runs instead of the teacher's choice is :class:`Perturbation`'s (DART noise, supervisor lags),
how much each pair counts :func:`pair_weight`'s. The methods and their sources: ``mca_gym.train.imitation``.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from mca_gym.baselines import make_policy
from mca_gym.train.cloning import normalizer_of, scaled

if TYPE_CHECKING:
    from mca_gym.train.imitation import WarmStart


@dataclass
class Demonstrations:
    """Raw observations and the teacher's labels, aggregated over rounds."""

    observations: list[np.ndarray] = field(default_factory=list)
    labels: list[Any] = field(default_factory=list)
    weights: list[float] = field(default_factory=list)
    """Weight of each pair in the cloning loss; 0 leaves it out (:func:`pair_weight`)."""

    def __len__(self) -> int:
        return len(self.observations)

    def append(self, observation: np.ndarray, label: Any, weight: float = 1.0) -> None:
        self.observations.append(observation)
        self.labels.append(label)
        self.weights.append(weight)

    def extend(self, observations: np.ndarray, labels: Any, weights: list[float]) -> None:
        """:meth:`append` each row of ``observations`` with its label and weight, in order."""
        self.observations.extend(observations)
        self.labels.extend(labels)
        self.weights.extend(weights)

    def training_set(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fitted pairs: float32 observations (raw), labels, and weights scaled to mean 1.

        Mean 1 keeps the loss on the scale of an unweighted one, so learning rates and the
        cloning term's ``coef`` mean the same with or without weights.
        """
        weights = np.array(self.weights, dtype=np.float32)
        keep = weights > 0.0
        return (
            np.array(self.observations, dtype=np.float32)[keep],
            np.array(self.labels)[keep],
            weights[keep] / weights[keep].mean(),
        )


def demonstration_env(
    env_id: str, num_envs: int, env_kwargs: dict[str, Any] | None = None
) -> tuple[Any, Callable[..., tuple[int, int, int]], bool]:
    """Where demonstrations are driven: (env, its roll-out, whether it is the supervisor task).

    One world: ``gym.make`` and :func:`roll_out`; more: ``gym.make_vec`` with autoreset off and
    :func:`roll_out_worlds`.
    """
    if num_envs == 1:
        env, driver = gym.make(env_id, **(env_kwargs or {})), roll_out
    else:
        env = gym.make_vec(env_id, num_envs=num_envs, autoreset_mode="Disabled", **(env_kwargs or {}))
        driver = roll_out_worlds
    return env, driver, isinstance(getattr(env, "single_action_space", env.action_space), gym.spaces.Discrete)


def teaching(
    env_id: str, config: WarmStart, env_kwargs: dict[str, Any] | None, rng: np.random.Generator
) -> tuple[Any, Callable[..., tuple[int, int, int]], bool, Any, Perturbation]:
    """What a teacher's roll-out needs, as ``config`` sets it up.

    Returns (env, its driver, whether it is the supervisor task, the teacher ``config.teacher`` on
    that env, the perturbation of ``config`` drawing from ``rng``).
    """
    env, driver, supervisor = demonstration_env(env_id, config.num_envs, env_kwargs)
    perturbation = Perturbation(config.noise, config.lag, supervisor, rng)
    return env, driver, supervisor, make_policy(config.teacher, env), perturbation


EXPERT, RANDOM, LAG, CLONE = "expert", "random", "lag", "clone"
"""What ran at a step: the expert's choice, a DART draw that differs from it, a lag, the clone's choice."""


@dataclass
class Perturbation:
    """What runs while the expert demonstrates, instead of its choice (its label stays its own).

    ``noise``: DART, Gaussian of that std on each action entry clipped to the box (flat task), or
    a uniformly drawn controller with that probability (supervisor task). ``lag`` (supervisor
    task): where the expert leaves the controller it ran the step before, that controller runs
    once more with this probability, checked first.
    """

    noise: float
    lag: float
    supervisor: bool
    rng: np.random.Generator

    def __call__(self, label: Any, previous: int | None) -> tuple[Any, str]:
        """(what runs, which of EXPERT, RANDOM, LAG) for the expert's ``label`` after its ``previous`` controller."""
        if self.lag and previous not in (None, label) and self.rng.random() < self.lag:
            return previous, LAG
        if not self.noise:
            return label, EXPERT
        if self.supervisor:
            executed = int(self.rng.integers(3)) if self.rng.random() < self.noise else label
            return executed, EXPERT if executed == label else RANDOM
        return self._gaussian(label), RANDOM

    def rows(self, labels: Any, previous: list[Any]) -> tuple[Any, list[str]]:
        """:meth:`__call__` on each label (row) in order, with the same draws: (what runs, which kinds).

        On the flat task (no lags there) one Gaussian draw of the whole (rows, 2) array gives each
        row's draw of its own call, in one call.
        """
        if self.supervisor or self.lag:
            pairs = [self(label, before) for label, before in zip(labels, previous, strict=True)]
            return [executed for executed, _ in pairs], [kind for _, kind in pairs]
        if not self.noise:
            return labels, [EXPERT] * len(labels)
        return self._gaussian(labels), [RANDOM] * len(labels)

    def _gaussian(self, labels: Any) -> np.ndarray:
        """DART's draw on the flat task: ``labels`` (one action or rows) plus Gaussian noise, clipped to the box."""
        return np.clip(labels + self.rng.normal(0.0, self.noise, size=np.shape(labels)), -1.0, 1.0).astype(np.float32)


def pair_weight(config: WarmStart | None, ran_before: str | None, first_pick: bool, switched: bool) -> float:
    """Weight of a (state, expert label) pair in the cloning loss; 0 keeps it out of the fit.

    ``ran_before``: what ran at the step before (EXPERT, RANDOM, LAG, CLONE; None after a
    reset). ``first_pick``: the episode's first supervisor pair (no previous controller in the
    observation). ``switched``: the expert leaves the controller it ran the step before.
    """
    if config is None:
        return 1.0  # WarmStart's defaults weigh every pair alike
    if ran_before == RANDOM and not config.fit_after_random:
        return 0.0  # its observation shows the random controller as the previous one
    if ran_before == LAG:
        return 1.0  # the correction of a late switch, not one of the expert's own
    if first_pick or switched:
        return config.switch_weight
    return 1.0


def roll_out(
    env: gym.Env,
    teacher: Any,
    clone: Any | None,
    supervisor: bool,
    steps: int,
    first_seed: int,
    data: Demonstrations,
    perturbation: Perturbation | None = None,
    config: WarmStart | None = None,
    seed_step: int = 1,
) -> tuple[int, int, int]:
    """Drive ``steps`` steps (the teacher, perturbed, if ``clone`` is None), labelling every state with the teacher.

    Episodes take the seeds ``first_seed``, ``first_seed + seed_step``, ... Returns (episodes
    ended, successes among them, next unused seed).
    """
    normalizer = normalizer_of(clone)
    seed = first_seed
    obs, _ = env.reset(seed=seed)
    state, start = None, np.ones(1, dtype=bool)
    episodes = successes = 0
    ran_before, previous = None, None  # previous: the expert's own controller of the step before
    for _ in range(steps):
        first_pick = supervisor and bool(start[0])
        action, state = teacher.predict(obs, state, start)
        start[:] = False
        label = int(state.modes[0]) if supervisor else action
        learned = None
        if clone is not None:
            learned, _ = clone.predict(scaled(normalizer, obs[None])[0], deterministic=True)
            learned = [int(learned) if supervisor else learned]
        (executed,), (ran_before,), (previous,) = _record(
            data, config, supervisor, obs[None], [label], learned, perturbation, [first_pick], [ran_before], [previous]
        )
        obs, _, terminated, truncated, info = env.step(executed)
        if terminated or truncated:
            episodes += 1
            successes += bool(info.get("is_success", False))
            seed += seed_step
            obs, _ = env.reset(seed=seed)
            start[:] = True
            ran_before, previous = None, None
    return episodes, successes, seed + seed_step


def roll_out_worlds(
    envs: gym.vector.VectorEnv,
    teacher: Any,
    clone: Any | None,
    supervisor: bool,
    steps: int,
    first_seed: int,
    data: Demonstrations,
    perturbation: Perturbation | None = None,
    config: WarmStart | None = None,
    seed_step: int = 1,
) -> tuple[int, int, int]:
    """:func:`roll_out` in the N worlds of ``envs`` at once (made with ``autoreset_mode="Disabled"``).

    Each new episode takes the next unused seed of ``first_seed``, ``first_seed + seed_step``,
    ..., given out in world order; at every step the worlds' pairs enter ``data`` in world order,
    and the perturbation draws for them in that order. Stops at ``steps`` pairs. Returns
    (episodes ended, successes, next unused seed).
    """
    normalizer = normalizer_of(clone)
    n, target = envs.num_envs, len(data) + steps
    obs, _ = envs.reset(seed=list(range(first_seed, first_seed + n * seed_step, seed_step)))
    seed = first_seed + n * seed_step
    state, start = None, np.ones(n, dtype=bool)
    episodes = successes = 0
    ran_before: list[str | None] = [None] * n
    previous: list[Any] = [None] * n
    while True:
        actions, state = teacher.predict(obs, state, start)
        labels = state.modes.tolist() if supervisor else actions
        learned = None if clone is None else clone.predict(scaled(normalizer, obs), deterministic=True)[0]
        executed = np.zeros(envs.action_space.shape, dtype=envs.action_space.dtype)
        m = min(n, target - len(data))
        mine = None if learned is None else (learned[:m].tolist() if supervisor else list(learned[:m]))
        executed[:m], ran_before[:m], previous[:m] = _record(
            data, config, supervisor, obs[:m], labels[:m], mine, perturbation, (start[:m] & supervisor).tolist(),
            ran_before[:m], previous[:m],
        )  # fmt: skip
        if len(data) >= target:
            return episodes, successes, seed
        obs, _, terminated, truncated, info = envs.step(executed)
        start = terminated | truncated
        if start.any():
            ended = np.flatnonzero(start)
            episodes += len(ended)
            successes += int(np.count_nonzero(info["is_success"][ended]))
            new_seeds: list[int | None] = [None] * n
            for i in ended.tolist():
                new_seeds[i], seed = seed, seed + seed_step
                ran_before[i] = previous[i] = None
            obs, _ = envs.reset(seed=new_seeds, options={"reset_mask": start})


def roll_out_in_processes(
    env_id: str, env_kwargs: dict[str, Any] | None, config: WarmStart, seed: int, first_seed: int, data: Demonstrations
) -> tuple[int, int, int]:
    """The teacher's ``config.steps`` demonstrations, perturbed, driven in ``config.processes`` processes at once.

    Process k drives ``config.num_envs`` worlds (:func:`demonstration_env`) on the seeds
    ``first_seed + k``, ``first_seed + k + processes``, ..., with a perturbation drawing from a
    generator seeded with ``[seed, k]``, for its share of the pairs (the first ``steps % processes``
    processes one more). Their pairs enter ``data`` process by process. Returns (episodes ended,
    successes, next seed no process used).
    """
    p = config.processes
    shares = [config.steps // p + (k < config.steps % p) for k in range(p)]
    with ProcessPoolExecutor(p, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [
            pool.submit(_drive_share, env_id, env_kwargs, config, seed, k, shares[k], first_seed) for k in range(p)
        ]
        results = [future.result() for future in futures]
    for _, _, _, observations, labels, weights in results:
        data.extend(observations, labels, weights.tolist())
    return sum(r[0] for r in results), sum(r[1] for r in results), max(r[2] for r in results)


def _drive_share(
    env_id: str, env_kwargs: dict[str, Any] | None, config: WarmStart, seed: int, k: int, steps: int, first_seed: int
) -> tuple[int, int, int, np.ndarray, np.ndarray, np.ndarray]:
    """Process k's share of :func:`roll_out_in_processes`: (episodes, successes, next seed, and its pairs)."""
    env, drive, supervisor, teacher, perturbation = teaching(
        env_id, config, env_kwargs, np.random.default_rng([seed, k])
    )
    data = Demonstrations()
    episodes, successes, next_seed = drive(
        env, teacher, None, supervisor, steps, first_seed + k, data, perturbation, config, seed_step=config.processes
    )
    env.close()
    observations = np.array(data.observations, dtype=np.float32)
    return episodes, successes, next_seed, observations, np.array(data.labels), np.array(data.weights)


def _record(
    data: Demonstrations,
    config: WarmStart | None,
    supervisor: bool,
    observations: np.ndarray,
    labels: Any,
    learned: list[Any] | None,
    perturbation: Perturbation | None,
    first_picks: list[bool],
    ran_before: list[str | None],
    previous: list[Any],
) -> tuple[Any, list[str], list[Any]]:
    """Append (state, expert label) pairs, weighted, one per row in order.

    Returns, per row: what runs, which kind, and the next step's ``previous``. What runs: the
    clone's ``learned`` choice if given, else the perturbed label, else the label. ``previous``:
    the expert's own controller of the step before (supervisor task), else None.
    """
    switched = [before is not None and label != before for label, before in zip(labels, previous, strict=True)]
    weights = [pair_weight(config, *row) for row in zip(ran_before, first_picks, switched, strict=True)]
    data.extend(observations, labels, weights)
    if learned is not None:
        executed, ran = learned, [CLONE] * len(learned)
    elif perturbation is not None:
        executed, ran = perturbation.rows(labels, previous)
    else:
        executed, ran = labels, [EXPERT] * len(weights)
    kept = [e if supervisor and r in (EXPERT, LAG) else None for e, r in zip(executed, ran, strict=True)]
    return executed, ran, kept
