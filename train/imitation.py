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
  Learning", CoRL 2017): the expert drives, but what runs is perturbed
  (``mca_gym.train.rollouts.Perturbation``) while the label stays its clean choice, so the data
  cover the states just off its path with the correction back. On the supervisor task a second
  perturbation, the *lag*, makes an expert's switch wait a step: the next pair shows the old
  controller with the new choice as its label, the state a clone reaches when it switches late.

How much each pair counts is ``mca_gym.train.rollouts.pair_weight``'s: on the supervisor task the
expert's own switches and each episode's first pick (no previous controller in the observation) can
weigh more, as keyframe-focused imitation weighs the frames where the expert's action changes (Wen
et al., ICML 2021), and the pair right after a random controller ran can be left out.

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

from dataclasses import dataclass
from typing import Any

import numpy as np
from mca_gym.train.cloning import fit
from mca_gym.train.rollouts import Demonstrations, roll_out_in_processes, teaching

from mca_gym import baselines
from mca_gym import validation as check

SUPERVISOR_ONLY = ("fit_after_random", "switch_weight", "lag")
"""WarmStart fields that act on controller switches, so only on the supervisor task."""
TEACHERS = (*baselines.EXPERT_VARIANTS, "expert-pid", "glc", "glc-expert-margin", "glc-closed-gaps")
"""Policies (names of ``mca_gym.baselines.make_policy``) that can teach: they act from any state they
are put in and expose their controller per env (``mca_gym.policies.ControllerState``). The expert's
variants at another safety margin (``expert-margin:M``, ``expert-no-stuck-flip-margin:M``, ...) teach too."""


def is_teacher(name: str) -> bool:
    """One of :data:`TEACHERS`, or an expert variant's ``NAME-margin:M`` with a margin M >= 0 [m]."""
    return name in TEACHERS or (name.partition(":")[0] in baselines.EXPERT_MARGINS and baselines.is_policy(name))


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
    processes: int = 1
    """Processes the teacher's demonstrations are driven in at once, each with ``num_envs`` worlds
    and every ``processes``-th seed; 1 drives them in this process. More give other pairs from the
    same seed (other episodes, other draws); DAgger rounds run in this process."""
    teacher: str = "expert"
    """Policy that drives the demonstrations and labels every state (one of ``TEACHERS``): ``expert``,
    the MCA on the observation, a variant of it (``expert-margin:0.15``: a 0.15 m safety margin;
    ``expert-no-stuck-flip-margin:0.175``: without rule 8's flip, at 0.175 m), or
    ``glc``, gLC* planning on each world's known map, which the learner does not observe
    (``glc-expert-margin``: with the expert's safety margin; ``glc-closed-gaps``: that, going round
    the pairs of obstacles with narrow gaps between them)."""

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
                "processes": check.Interval(1, 64),
            },
        )
        needs_demonstrations = [
            name
            for name, value in (("noise", self.noise), ("dagger_rounds", self.dagger_rounds), ("coef", self.coef))
            if value
        ] + [name for name in SUPERVISOR_ONLY if getattr(self, name) != getattr(WarmStart, name)]
        if not is_teacher(self.teacher):
            raise ValueError(
                f"warm_start.teacher must be one of {', '.join(TEACHERS)} or {baselines.MARGIN}:M "
                f"(a safety margin M >= 0 in metres; NAME-margin:M for the variant NAME), got {self.teacher!r}"
            )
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

    Round 0: the teacher (``config.teacher``) drives, perturbed by ``rollouts.Perturbation``
    (DART noise, lags; draws from a generator seeded with ``seed``); each DAgger round the clone
    drives ``config.steps`` steps, in one env or in ``config.num_envs`` worlds at once
    (``mca_gym.train.rollouts``). Every state is labelled by the teacher: its (v, w) action (flat
    task) or its controller (supervisor task), weighted by ``rollouts.pair_weight``. After every
    round the actor is refitted for ``config.epochs`` epochs on all labels so far. The rollouts also feed
    VecNormalize's observation statistics, so the clone sees observations scaled as PPO will.
    Episodes use seeds from ``seed + 500_000`` on, apart from training's and evaluation's.

    Returns each round's report and the demonstrations (for ``cloning.CloningRegulariser``).

    Raises:
        ValueError: no steps, or supervisor-only fields on a flat task.
    """
    if config.steps <= 0:
        raise ValueError(f"warm start needs a positive number of steps, got {config.steps}")
    env, roll_out, supervisor, teacher, perturbation = teaching(env_id, config, env_kwargs, np.random.default_rng(seed))
    config.check_task(supervisor, env_id)
    data = Demonstrations()
    reports = []
    next_seed = seed + 500_000
    for round_ in range(config.dagger_rounds + 1):
        clone = None if round_ == 0 else model
        if clone is None and config.processes > 1:
            episodes, successes, next_seed = roll_out_in_processes(env_id, env_kwargs, config, seed, next_seed, data)
        else:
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
