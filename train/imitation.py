"""Warm starts of a PPO actor from the MCA expert: behaviour cloning, DART and DAgger.

Behaviour cloning (round 0) fits the actor to the expert's choices on states the *expert*
visits. A clone's small errors take it to states the expert never showed it, and errors compound
there (Ross, Gordon and Bagnell, "A Reduction of Imitation Learning and Structured Prediction to
No-Regret Online Learning", AISTATS 2011). Each DAgger round therefore lets the *clone* drive, asks
the expert what it would do at every state the clone reached, adds those labels to the data and
refits on all of it.

The expert acts on the observation alone (``mca_gym.policies.ExpertPolicy``), so it can label the
clone's states: its dead reckoning reads the applied (v, w) from the observation, whoever chose
them. Its supervisor memory (active mode, escape radius) follows its own choices, not the
clone's; that is the usual approximation of a stateful DAgger expert.

DART (Laskey, Lee, Fox, Dragan and Goldberg, "DART: Noise Injection for Robust Imitation
Learning", CoRL 2017) is the other answer to compounding errors: the *expert* drives, but the
action it executes is perturbed (``noise``), while the label is its clean choice. The demonstrations
then cover the states just off the expert's path, labelled with the correction back, and, unlike
DAgger's, the expert's memory is of the path actually driven. On the supervisor task, the pair
right after a random controller ran shows that controller as the previous one, with the expert's
different choice as the label; fitting such pairs teaches the clone to drop a controller it has
just picked, the one- to three-step blips at mode boundaries. ``fit_after_random=False`` leaves
them out: the blips go, and more episodes time out (``docs/experiments/2026-12-14-ppo-training.md``): the
previous controller, which the observation holds, is the label in nearly every pair, and the
pairs where the expert switches (1.4% of them) are too few to learn where an avoidance ends.
``switch_weight`` weighs those pairs up in the loss, as keyframe-focused imitation does with
the frames where the expert's action changes (Wen et al., "Keyframe-Focused Visual Imitation
Learning", ICML 2021), and with them each episode's first pair, whose observation holds no
previous controller. A clone that misses such a frame switches late, and is then where the
expert never was: still in the old controller past the switch point. ``lag`` puts those states
in the demonstrations, DART aimed at that error: where the expert switches, the old controller
runs one more step with probability ``lag`` (again at the next step, so lags are geometric),
and the next pair shows the old controller with the expert's new choice as the label. Unlike a
random controller, a lag never shows the clone a controller the expert did not run just before,
so it teaches no early exits. ``wrong_side`` aims at the clone's other error, entering an
avoidance on the side the expert does not take: where the expert enters one, the other side
runs instead with that probability, and the next pair shows it with the expert's side as the
label (held on, like a late switch, with probability ``lag``).

``side_weight`` adds data for the side decision itself. The clone picks the other side at about
one in ten of the expert's entries (seeds 900,000 on), while the observation alone fixes the
expert's side in all but 2% of them: the side is a shortest-path question over the sensed
obstacles, and the entries (0.7% of the pairs) are few examples of it. At every step where the
expert holds an avoidance, the side it holds is a label for that question too. A *side pair*
copies that observation with the previous controller shown as attraction (as at an entry) and
fits only the side given avoidance, log p(side) - log(p(cw) + p(ccw)), so it says nothing about
*whether* to avoid there. Measured (``docs/experiments/2026-12-14-ppo-training.md``): with weight 1, success
moved within the spread between seeds, and the clone's side at the expert's entry states
stayed as often wrong as without them. Off by default; the shipped model does not use them.

``CloningRegulariser`` keeps the demonstrations in play during PPO: after each PPO update it
takes as many gradient steps on the labels' negative log-likelihood, weighted, as the update took
on PPO's loss. Alternating the two approximates minimising L_PPO + coef * L_BC, the
demonstration-augmented policy gradient (Rajeswaran et al., "Learning Complex Dexterous
Manipulation with Deep Reinforcement Learning and Demonstrations", RSS 2018), which holds the
policy near the expert where PPO's advantages are too noisy to tell two near-equal paths apart.

Written by hand on the SB3 policy: the ``imitation`` package pins gymnasium ~0.29 and SB3 ~2.2.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from mca_gym.controllers.mode import Mode
from mca_gym.policies import ExpertPolicy

_OTHER_SIDE = {Mode.AVOID_CW: Mode.AVOID_CCW, Mode.AVOID_CCW: Mode.AVOID_CW}
SIDE_LABEL_OFFSET = 3
"""A supervisor label ``side + 3`` (4: cw, 5: ccw) is a side pair's: the side given avoidance."""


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
    """What one round's driver did: the expert (round 0) or the clone."""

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
    model: Any,
    env_id: str,
    steps: int,
    epochs: int,
    seed: int,
    dagger_rounds: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    noise: float = 0.0,
    fit_after_random: bool = True,
    switch_weight: float = 1.0,
    lag: float = 0.0,
    wrong_side: float = 0.0,
    side_weight: float = 0.0,
) -> tuple[list[RoundReport], Demonstrations]:
    """Behaviour cloning on ``steps`` expert transitions, then ``dagger_rounds`` DAgger rounds.

    ``noise`` perturbs what the expert executes in round 0 (DART), never its labels. Flat task:
    Gaussian noise of that standard deviation on each action entry (the action spans [-1, 1]),
    clipped to the box. Supervisor task: with that probability, a uniformly drawn controller
    runs instead of the expert's. The draws come from a generator seeded with ``seed``.

    Each DAgger round lets the clone drive ``steps`` steps. After every round the actor is
    refitted for ``epochs`` epochs on all labels so far.

    Flat task: the label is the expert's (v, w) action. Supervisor task: its active controller.
    The rollouts also feed VecNormalize's observation statistics, so the clone sees observations
    scaled as PPO will. Episodes use seeds from ``seed + 500_000`` on, apart from training's
    and evaluation's.

    Supervisor task: ``fit_after_random`` False leaves out the pair right after a random
    controller ran; ``switch_weight`` weighs the pairs where the expert switches controller
    (see ``_roll_out``); ``lag`` is the probability that, where the expert switches, the
    controller of the step before runs once more (and again at the next step, so lags are
    geometric): the pair after a lag shows the old controller with the expert's new choice as
    the label, the state a clone reaches when it switches late; ``wrong_side`` is the probability
    that, where the expert enters an avoidance from attraction, the other side runs instead
    (then kept with probability ``lag`` per step, as a late switch back), the state a clone
    reaches when it enters on the wrong side; ``side_weight`` > 0 adds a side pair of that weight
    for every pair where the expert holds an avoidance (module docstring).

    Returns each round's report and the demonstrations (for ``CloningRegulariser``).
    """
    if steps <= 0:
        raise ValueError(f"warm start needs a positive number of steps, got {steps}")
    if dagger_rounds < 0:
        raise ValueError(f"dagger_rounds must be >= 0, got {dagger_rounds}")
    if not 0.0 <= noise <= 1.0:
        raise ValueError(f"noise must lie in [0, 1] (action std or switch probability), got {noise}")
    if not (np.isfinite(switch_weight) and switch_weight > 0.0):
        raise ValueError(f"switch_weight must be a positive number, got {switch_weight}")
    if not 0.0 <= lag < 1.0:
        raise ValueError(f"lag must be a probability in [0, 1), got {lag}")
    if not 0.0 <= wrong_side <= 1.0:
        raise ValueError(f"wrong_side must be a probability in [0, 1], got {wrong_side}")
    if not (np.isfinite(side_weight) and side_weight >= 0.0):
        raise ValueError(f"side_weight must be a number >= 0, got {side_weight}")
    env = gym.make(env_id, **(env_kwargs or {}))
    supervisor = isinstance(env.action_space, gym.spaces.Discrete)
    if (lag or wrong_side or side_weight) and not supervisor:
        raise ValueError(
            f"lag, wrong_side and side_weight act on avoidance sides and switches, so they need the supervisor "
            f"task, not {env_id}"
        )
    expert = ExpertPolicy.for_env(env)
    data = Demonstrations()
    reports = []
    next_seed = seed + 500_000
    rng = np.random.default_rng(seed)
    perturb = _perturbation(noise, supervisor, rng)
    lags = (lambda: rng.random() < lag) if lag else None
    wrong_sides = (lambda: rng.random() < wrong_side) if wrong_side else None
    for round_ in range(dagger_rounds + 1):
        clone = None if round_ == 0 else model
        episodes, successes, next_seed = _roll_out(
            env,
            expert,
            clone,
            supervisor,
            steps,
            next_seed,
            data,
            perturb if clone is None else None,
            fit_after_random,
            switch_weight,
            lags if clone is None else None,
            wrong_sides if clone is None else None,
            side_weight if clone is None else 0.0,
        )
        loss = _fit(model, data, epochs, seed + round_, new=steps)
        reports.append(
            RoundReport(
                round=round_,
                driver="expert" if clone is None else "clone",
                transitions=len(data),
                episodes=episodes,
                success_rate=successes / episodes if episodes else float("nan"),
                fit_loss=loss,
            )
        )
    env.close()
    return reports, data


def _roll_out(
    env: gym.Env,
    expert: ExpertPolicy,
    clone: Any | None,
    supervisor: bool,
    steps: int,
    first_seed: int,
    data: Demonstrations,
    perturb: Callable[[Any], Any] | None = None,
    fit_after_random: bool = True,
    switch_weight: float = 1.0,
    lags: Callable[[], bool] | None = None,
    wrong_sides: Callable[[], bool] | None = None,
    side_weight: float = 0.0,
) -> tuple[int, int, int]:
    """Drive ``steps`` steps (expert if ``clone`` is None), labelling every state with the expert.

    ``perturb(label) -> executed action`` turns the expert's choice into what runs (DART).
    Supervisor task with the expert driving: ``fit_after_random`` False gives the pair after a
    step where a random controller ran instead of the expert's weight 0 (kept, not fitted);
    ``switch_weight`` is the weight of a pair where the expert leaves the controller it ran the
    step before (its mode switches, 1.4% of the pairs) and of an episode's first pair, where the
    observation holds no previous controller. ``lags()`` True makes an expert's switch wait one
    step, the controller it left running again; ``wrong_sides()`` True makes an expert's entry
    into an avoidance run the other side. The pair after either weighs 1. ``side_weight`` > 0:
    where the expert holds the avoidance it ran the step before, a side pair of that weight too.

    Returns (episodes ended, successes among them, next unused seed).
    """
    normalizer = _normalizer(clone)
    seed = first_seed
    obs, _ = env.reset(seed=seed)
    state, start = None, np.ones(1, dtype=bool)
    episodes = successes = 0
    after_random, after_detour, own_previous = False, False, None
    for _ in range(steps):
        first_pick = supervisor and bool(start[0])  # no previous controller in the observation
        action, state = expert.predict(obs, state, start)
        start[:] = False
        label = int(state.modes[0]) if supervisor else action
        # Supervisor task under DART: after a random controller the observation shows it as the
        # previous one, and the label (the expert's choice) differs from it. Such pairs teach the
        # clone to leave a controller it has just picked, which it then does after its own early
        # picks at a mode boundary (1-3-step blips).
        if after_random and not fit_after_random:
            weight = 0.0
        elif after_detour:  # a correction of the perturbation, not one of the expert's own switches
            weight = 1.0
        elif first_pick or (own_previous is not None and label != own_previous):
            weight = switch_weight
        else:
            weight = 1.0
        data.append(obs, label, weight)
        if side_weight and label in _OTHER_SIDE and label == own_previous:
            data.append(_as_entry(obs, env), label + SIDE_LABEL_OFFSET, side_weight)
        # a detour is a lag or a wrong side: an error of the clone's kind, corrected at the next pair
        executed, detour = label, False
        if clone is not None:
            learned, _ = clone.predict(_scaled(normalizer, obs[None])[0], deterministic=True)
            executed = int(learned) if supervisor else learned
        elif lags is not None and own_previous not in (None, label) and lags():
            executed, detour = own_previous, True
        elif wrong_sides is not None and own_previous == Mode.ATTRACTION and label in _OTHER_SIDE and wrong_sides():
            executed, detour = _OTHER_SIDE[label], True
        elif perturb is not None:
            executed = perturb(label)
        experts_own = supervisor and clone is None and executed == label
        after_random = supervisor and clone is None and not (experts_own or detour)
        own_previous = executed if experts_own or detour else None
        after_detour = detour
        obs, _, terminated, truncated, info = env.step(executed)
        if terminated or truncated:
            episodes += 1
            successes += bool(info.get("is_success", False))
            seed += 1
            obs, _ = env.reset(seed=seed)
            start[:] = True
            after_random, after_detour, own_previous = False, False, None
    return episodes, successes, seed + 1


def _as_entry(obs: np.ndarray, env: gym.Env) -> np.ndarray:
    """``obs`` with the previous controller shown as attraction, as where an avoidance begins."""
    previous = env.unwrapped.layout.slices["previous_mode"]
    entry = obs.copy()
    entry[previous] = 0.0
    entry[previous.start + Mode.ATTRACTION] = 1.0
    return entry


def _perturbation(noise: float, supervisor: bool, rng: np.random.Generator) -> Callable[[Any], Any] | None:
    """DART's executed action: the label perturbed by ``noise`` (see ``warm_start``); None without noise."""
    if noise == 0.0:
        return None
    if supervisor:
        return lambda mode: int(rng.integers(3)) if rng.random() < noise else mode
    return lambda action: np.clip(action + rng.normal(0.0, noise, size=np.shape(action)), -1.0, 1.0).astype(np.float32)


def _normalizer(model: Any | None) -> Any | None:
    from stable_baselines3.common.vec_env import VecNormalize

    venv = None if model is None else model.get_env()
    return venv if isinstance(venv, VecNormalize) else None


def _scaled(normalizer: Any | None, observations: np.ndarray) -> np.ndarray:
    """Observations as the policy sees them: VecNormalize-scaled (if any), float32."""
    scaled = observations if normalizer is None else normalizer.normalize_obs(observations)
    return np.asarray(scaled, dtype=np.float32)


def _fit(model: Any, data: Demonstrations, epochs: int, seed: int, new: int) -> float:
    """Maximise the actor's log-likelihood of the labels (the whole aggregate, ``epochs`` passes).

    The newest ``new`` observations update VecNormalize's running statistics first.
    """
    import torch

    normalizer = _normalizer(model)
    if normalizer is not None:
        normalizer.obs_rms.update(np.array(data.observations[-new:], dtype=np.float32))
    obs, labels, weights = data.training_set()
    obs = _scaled(normalizer, obs)
    policy = model.policy
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-3)
    obs_t = torch.as_tensor(obs, device=policy.device)
    labels_t = torch.as_tensor(labels, device=policy.device)
    weights_t = torch.as_tensor(weights, device=policy.device)
    generator = torch.Generator().manual_seed(seed)
    losses = []
    policy.set_training_mode(True)
    for _ in range(epochs):
        order = torch.randperm(len(obs_t), generator=generator)
        for batch in order.split(256):
            loss = cloning_loss(policy, obs_t[batch], labels_t[batch], weights_t[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
    policy.set_training_mode(False)
    return float(np.mean(losses[-10:]))


def cloning_loss(policy: Any, observations: Any, labels: Any, weights: Any | None = None) -> Any:
    """Mean (``weights``-weighted) negative log-likelihood of the expert's labels under the policy (torch scalar).

    Side labels (``side + SIDE_LABEL_OFFSET``, supervisor task) count the side given avoidance:
    log p(side) - log(p(cw) + p(ccw)).
    """
    import torch

    distribution = policy.get_distribution(observations)
    if labels.dtype.is_floating_point or not bool((labels >= SIDE_LABEL_OFFSET).any()):
        return _weighted_mean(-distribution.log_prob(labels), weights)
    side = labels >= SIDE_LABEL_OFFSET
    actions = torch.where(side, labels - SIDE_LABEL_OFFSET, labels)
    log_probs = distribution.distribution.logits  # normalised: log p of each controller
    given_avoidance = log_probs.gather(1, actions[:, None])[:, 0] - torch.logsumexp(
        log_probs[:, [Mode.AVOID_CW, Mode.AVOID_CCW]], dim=1
    )
    return _weighted_mean(-torch.where(side, given_avoidance, distribution.log_prob(actions)), weights)


def _weighted_mean(losses: Any, weights: Any | None) -> Any:
    return (losses if weights is None else weights * losses).mean()


class CloningRegulariser(BaseCallback):
    """After each PPO update (from step ``start`` on), ``coef`` x the cloning loss, minimised.

    It takes as many minibatch steps (of PPO's batch size, drawn with replacement from
    ``data``) as the update took, through PPO's own optimizer and gradient clipping, so ``coef``
    weighs the term against PPO's loss. Observations are scaled with the current VecNormalize
    statistics at each step. ``start``: the end of a critic-only warm-up, when the actor
    begins to learn. Logs ``train/bc_loss`` (the unweighted loss).
    """

    def __init__(self, data: Demonstrations, coef: float, start: int, seed: int) -> None:
        super().__init__()
        if coef <= 0.0 or not np.isfinite(coef):
            raise ValueError(f"the cloning term's weight must be a positive number, got {coef}")
        if not len(data):
            raise ValueError("the cloning term needs demonstrations; run a warm start first")
        self.coef, self.start = coef, start
        self.observations, self.labels, self.weights = data.training_set()
        self.rng = np.random.default_rng(seed)
        self.updates_seen = 0

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        # the last PPO update has no rollout after it; without this the saved model would lack
        # its cloning steps and differ from the policy of the last checkpoint by one PPO update
        self._on_rollout_start()

    def _on_rollout_start(self) -> None:
        ppo = self.model
        if ppo._n_updates == self.updates_seen:  # no PPO update since the last call
            return
        self.updates_seen = ppo._n_updates
        if self.num_timesteps < self.start:
            return
        self._minimise(ppo.n_epochs * -(-ppo.n_steps * ppo.n_envs // ppo.batch_size))

    def _minimise(self, batches: int) -> None:
        import torch

        ppo, policy = self.model, self.model.policy
        normalizer = _normalizer(ppo)
        losses = []
        policy.set_training_mode(True)
        for _ in range(batches):
            index = self.rng.integers(len(self.observations), size=ppo.batch_size)
            loss = cloning_loss(
                policy,
                torch.as_tensor(_scaled(normalizer, self.observations[index]), device=policy.device),
                torch.as_tensor(self.labels[index], device=policy.device),
                torch.as_tensor(self.weights[index], device=policy.device),
            )
            policy.optimizer.zero_grad()
            (self.coef * loss).backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), ppo.max_grad_norm)
            policy.optimizer.step()
            losses.append(loss.item())
        policy.set_training_mode(False)
        self.logger.record("train/bc_loss", float(np.mean(losses)))
