"""Warm starts of a PPO actor from a teacher (the MCA expert by default): cloning, DART, DAgger, a cloning term.

Behaviour cloning (round 0) fits the actor to the expert's choices on states the *expert*
visits. A clone's small errors take it to states the expert never showed it, and errors compound
there (Ross, Gordon and Bagnell, "A Reduction of Imitation Learning and Structured Prediction to
No-Regret Online Learning", AISTATS 2011). Two answers are implemented:

* **DAgger** rounds let the *clone* drive, ask the expert what it would do at every state the clone
  reached, add those labels and refit on all of it. The expert acts on the observation alone
  (``mca_gym.policies.ExpertPolicy``), so it can label the clone's states; its supervisor memory
  follows its own choices, the usual approximation of a stateful DAgger expert.
* **DART** (Laskey, Lee, Fox, Dragan and Goldberg, "DART: Noise Injection for Robust Imitation
  Learning", CoRL 2017): the expert drives, but what runs is perturbed (:class:`Perturbation`)
  while the label stays its clean choice, so the data cover the states just off its path with the
  correction back. On the supervisor task a second perturbation, the *lag*, makes an expert's
  switch wait a step: the next pair shows the old controller with the new choice as its label,
  the state a clone reaches when it switches late.

How much each pair counts is :func:`pair_weight`'s: on the supervisor task the expert's own
switches and each episode's first pick (no previous controller in the observation) can weigh
more, as keyframe-focused imitation weighs the frames where the expert's action changes (Wen et
al., ICML 2021), and the pair right after a random controller ran can be left out.

``mca_gym.train.cloning.CloningRegulariser`` keeps the demonstrations in play during PPO: after
each PPO update it takes as many gradient steps on the labels' weighted negative log-likelihood
as the update took on PPO's loss.

The teacher is the MCA expert unless ``WarmStart.teacher`` names another policy of
:data:`TEACHERS`: a variant of the expert, or ``glc``, the gLC* planner on each world's known map
followed by the reactive controllers. gLC* reads the map, which the learner does not observe (a
privileged teacher, as in Chen, Zhou, Koltun and Kraehenbuehl, "Learning by Cheating", CoRL 2019),
and its paths are shorter than the expert's; it labels a perturbed or clone-driven state with the
command that follows its plan from there, replanning when the robot strays from it.

Written by hand on the SB3 policy: the ``imitation`` package pins gymnasium ~0.29 and SB3 ~2.2.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from mca_gym.baselines import make_policy
from mca_gym.train.cloning import fit, normalizer_of, scaled

from mca_gym import validation as check

SUPERVISOR_ONLY = ("fit_after_random", "switch_weight", "lag")
"""WarmStart fields that act on controller switches, so only on the supervisor task."""
TEACHERS = ("expert", "expert-pid", "expert-local", "expert-afresh", "glc")
"""Policies (names of ``mca_gym.baselines.make_policy``) that can teach: they act from any state they
are put in and expose their controller per env (``mca_gym.policies.ControllerState``)."""


@dataclass(frozen=True)
class WarmStart:
    """Warm start of the actor from a teacher, and the cloning term during PPO; off with ``steps`` 0."""

    steps: int = 0
    """Teacher transitions to clone (and, per DAgger round, clone-driven transitions to label)."""
    epochs: int = 20
    """Epochs of behaviour cloning over the demonstrations (again after each DAgger round)."""
    noise: float = 0.0
    """DART: action std on each entry of the [-1, 1] action (flat task), or the probability that a
    uniformly drawn controller runs instead of the expert's (supervisor task)."""
    dagger_rounds: int = 0
    """DAgger rounds after cloning: the clone drives, the expert labels."""
    critic_warmup_steps: int = 0
    """First PPO steps that train only the value function."""
    coef: float = 0.0
    """Weight of the cloning term on the demonstrations during PPO (0: none)."""
    fit_after_random: bool = True
    """Supervisor task with noise: also fit the pair right after a random controller ran."""
    switch_weight: float = 1.0
    """Supervisor task: weight of the pairs where the expert switches controller, and of each
    episode's first pair."""
    lag: float = 0.0
    """Supervisor task: probability that, where the expert switches, the previous controller runs
    one more step (repeated, so lags are geometric)."""
    num_envs: int = 1
    """Worlds the demonstrations are driven in at once: 1 drives ``gym.make`` (pymunk) one episode
    at a time; more drive the batched core (``gym.make_vec``), which gives other pairs from the
    same seed (other episodes run side by side and share the perturbation's draws)."""
    teacher: str = "expert"
    """Policy that drives the demonstrations and labels every state (one of ``TEACHERS``): ``expert``,
    the MCA on the observation, or ``glc``, gLC* planning on each world's known map, which the
    learner does not observe."""

    def __post_init__(self) -> None:
        check.fields(
            self,
            {
                "steps": check.NON_NEGATIVE,
                "epochs": check.Interval(1, 10_000),
                "noise": check.PROBABILITY,
                "dagger_rounds": check.Interval(0, 1000),
                "critic_warmup_steps": check.NON_NEGATIVE,
                "coef": check.Interval(0.0, 1e6),
                "switch_weight": check.Interval(0.0, 1e6, low_open=True),
                "lag": check.Interval(0.0, 1.0, high_open=True),  # 1 would never let the expert switch
                "num_envs": check.Interval(1, 4096),
            },
        )
        needs_demonstrations = [
            name
            for name, value in (("noise", self.noise), ("dagger_rounds", self.dagger_rounds), ("coef", self.coef))
            if value
        ] + [name for name in SUPERVISOR_ONLY if getattr(self, name) != getattr(WarmStart, name)]
        if self.teacher not in TEACHERS:
            raise ValueError(f"warm_start.teacher must be one of {', '.join(TEACHERS)}, got {self.teacher!r}")
        if needs_demonstrations and not self.steps:
            raise ValueError(f"warm_start.{needs_demonstrations[0]} needs warm_start.steps > 0 (the demonstrations)")

    def check_task(self, supervisor: bool, env_id: str) -> None:
        """Refuse the supervisor-only fields on a flat task."""
        changed = [name for name in SUPERVISOR_ONLY if getattr(self, name) != getattr(WarmStart, name)]
        if changed and not supervisor:
            raise ValueError(
                f"warm_start.{changed[0]} acts on controller switches, so it applies to the supervisor task only, "
                f"not to {env_id}"
            )


@dataclass
class Demonstrations:
    """Raw observations and the expert's labels, aggregated over rounds."""

    observations: list[np.ndarray] = field(default_factory=list)
    labels: list[Any] = field(default_factory=list)
    weights: list[float] = field(default_factory=list)
    """Weight of each pair in the cloning loss; 0 leaves it out (see ``_roll_out``)."""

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


@dataclass
class RoundReport:
    """What one round's driver did: the teacher (round 0) or the clone."""

    round: int
    driver: str
    transitions: int
    episodes: int
    """Episodes that ended within the round."""
    success_rate: float
    """Share of those that reached the goal (NaN when none ended)."""
    fit_loss: float
    """Mean negative log-likelihood of the labels over the last fitting batches."""


def warm_start(
    model: Any, env_id: str, config: WarmStart, seed: int, env_kwargs: dict[str, Any] | None = None
) -> tuple[list[RoundReport], Demonstrations]:
    """Behaviour cloning on ``config.steps`` teacher transitions, then ``config.dagger_rounds`` DAgger rounds.

    Round 0: the teacher (``config.teacher``) drives, perturbed by :class:`Perturbation` (DART
    noise, lags; draws from a generator seeded with ``seed``); each DAgger round the clone drives
    ``config.steps`` steps, in one env or in ``config.num_envs`` worlds at once (:func:`_roll_out_worlds`).
    Every state is labelled by the teacher: its (v, w) action (flat task) or its controller
    (supervisor task), weighted by :func:`pair_weight`. After every round the actor
    is refitted for ``config.epochs`` epochs on all labels so far. The rollouts also feed
    VecNormalize's observation statistics, so the clone sees observations scaled as PPO will.
    Episodes use seeds from ``seed + 500_000`` on, apart from training's and evaluation's.

    Returns each round's report and the demonstrations (for ``cloning.CloningRegulariser``).

    Raises:
        ValueError: no steps, or supervisor-only fields on a flat task.
    """
    if config.steps <= 0:
        raise ValueError(f"warm start needs a positive number of steps, got {config.steps}")
    env, roll_out, supervisor = demonstration_env(env_id, config.num_envs, env_kwargs)
    config.check_task(supervisor, env_id)
    teacher = make_policy(config.teacher, env)
    data = Demonstrations()
    reports = []
    next_seed = seed + 500_000
    perturbation = Perturbation(config.noise, config.lag, supervisor, np.random.default_rng(seed))
    for round_ in range(config.dagger_rounds + 1):
        clone = None if round_ == 0 else model
        episodes, successes, next_seed = roll_out(
            env, teacher, clone, supervisor, config.steps, next_seed, data, perturbation, config
        )
        loss = fit(model, data, config.epochs, seed + round_, new=config.steps)
        reports.append(
            RoundReport(
                round=round_,
                driver=config.teacher if clone is None else "clone",
                transitions=len(data),
                episodes=episodes,
                success_rate=successes / episodes if episodes else float("nan"),
                fit_loss=loss,
            )
        )
    env.close()
    return reports, data


def demonstration_env(
    env_id: str, num_envs: int, env_kwargs: dict[str, Any] | None = None
) -> tuple[Any, Callable[..., tuple[int, int, int]], bool]:
    """Where demonstrations are driven: (env, its roll-out, whether it is the supervisor task).

    One world: ``gym.make`` and :func:`_roll_out`; more: ``gym.make_vec`` with autoreset off and
    :func:`_roll_out_worlds`.
    """
    if num_envs == 1:
        env, roll_out = gym.make(env_id, **(env_kwargs or {})), _roll_out
    else:
        env = gym.make_vec(env_id, num_envs=num_envs, autoreset_mode="Disabled", **(env_kwargs or {}))
        roll_out = _roll_out_worlds
    return env, roll_out, isinstance(getattr(env, "single_action_space", env.action_space), gym.spaces.Discrete)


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


def pair_weight(config: WarmStart, ran_before: str | None, first_pick: bool, switched: bool) -> float:
    """Weight of a (state, expert label) pair in the cloning loss; 0 keeps it out of the fit.

    ``ran_before``: what ran at the step before (EXPERT, RANDOM, LAG, CLONE; None after a
    reset). ``first_pick``: the episode's first supervisor pair (no previous controller in the
    observation). ``switched``: the expert leaves the controller it ran the step before.
    """
    if ran_before == RANDOM and not config.fit_after_random:
        return 0.0  # its observation shows the random controller as the previous one
    if ran_before == LAG:
        return 1.0  # the correction of a late switch, not one of the expert's own
    if first_pick or switched:
        return config.switch_weight
    return 1.0


def _roll_out(
    env: gym.Env,
    teacher: Any,
    clone: Any | None,
    supervisor: bool,
    steps: int,
    first_seed: int,
    data: Demonstrations,
    perturbation: Perturbation | None = None,
    config: WarmStart | None = None,
) -> tuple[int, int, int]:
    """Drive ``steps`` steps (the teacher, perturbed, if ``clone`` is None), labelling every state with the teacher.

    Returns (episodes ended, successes among them, next unused seed).
    """
    config = config or WarmStart()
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
            seed += 1
            obs, _ = env.reset(seed=seed)
            start[:] = True
            ran_before, previous = None, None
    return episodes, successes, seed + 1


def _roll_out_worlds(
    envs: gym.vector.VectorEnv,
    teacher: Any,
    clone: Any | None,
    supervisor: bool,
    steps: int,
    first_seed: int,
    data: Demonstrations,
    perturbation: Perturbation | None = None,
    config: WarmStart | None = None,
) -> tuple[int, int, int]:
    """:func:`_roll_out` in the N worlds of ``envs`` at once (made with ``autoreset_mode="Disabled"``).

    Each new episode takes the next unused seed, given out in world order; at every step the
    worlds' pairs enter ``data`` in world order, and the perturbation draws for them in that
    order. Stops at ``steps`` pairs. Returns (episodes ended, successes, next unused seed).
    """
    config = config or WarmStart()
    normalizer = normalizer_of(clone)
    n, target = envs.num_envs, len(data) + steps
    obs, _ = envs.reset(seed=list(range(first_seed, first_seed + n)))
    seed = first_seed + n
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
                new_seeds[i], seed = seed, seed + 1
                ran_before[i] = previous[i] = None
            obs, _ = envs.reset(seed=new_seeds, options={"reset_mask": start})


def _record(
    data: Demonstrations,
    config: WarmStart,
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
