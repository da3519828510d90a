"""Behaviour cloning on an SB3 actor: the loss, a fit to demonstrations, and the cloning term during PPO.

:func:`fit` maximises the actor's log-likelihood of the expert's labels (the warm starts of
``mca_gym.train.imitation``); :class:`CloningRegulariser` keeps the demonstrations in play during
PPO, an alternating form of the demonstration-augmented policy gradient (Rajeswaran et al.,
"Learning Complex Dexterous Manipulation with Deep Reinforcement Learning and Demonstrations",
RSS 2018). Observations are scaled as the policy sees them (VecNormalize, if the model has one).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from mca_gym.train.adam import ADAM_KWARGS, adam_step
from stable_baselines3.common.callbacks import BaseCallback

if TYPE_CHECKING:
    from mca_gym.train.rollouts import Demonstrations


def normalizer_of(model: Any | None) -> Any | None:
    """The model's VecNormalize wrapper, or None (no model, or unnormalised observations)."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = None if model is None else model.get_env()
    return venv if isinstance(venv, VecNormalize) else None


def scaled(normalizer: Any | None, observations: np.ndarray) -> np.ndarray:
    """Observations as the policy sees them: VecNormalize-scaled (if any), float32."""
    scaled = observations if normalizer is None else normalizer.normalize_obs(observations)
    return np.asarray(scaled, dtype=np.float32)


def fit(model: Any, data: Demonstrations, epochs: int, seed: int, new: int) -> float:
    """Maximise the actor's log-likelihood of the labels (the whole aggregate, ``epochs`` passes).

    The newest ``new`` observations update VecNormalize's running statistics first.
    """
    normalizer = normalizer_of(model)
    if normalizer is not None:
        normalizer.obs_rms.update(np.array(data.observations[-new:], dtype=np.float32))
    obs, labels, weights = data.training_set()
    obs = scaled(normalizer, obs)
    policy = model.policy
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-3, **ADAM_KWARGS)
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
            adam_step(optimizer)
            losses.append(loss.item())
    policy.set_training_mode(False)
    return float(np.mean(losses[-10:]))


def cloning_loss(policy: Any, observations: Any, labels: Any, weights: Any | None = None) -> Any:
    """Mean (``weights``-weighted) negative log-likelihood of the expert's labels under the policy (torch scalar)."""
    return _weighted_mean(-policy.get_distribution(observations).log_prob(labels), weights)


def _weighted_mean(losses: Any, weights: Any | None) -> Any:
    return (losses if weights is None else weights * losses).mean()


class CloningRegulariser(BaseCallback):
    """After each PPO update (from step ``start`` on), ``coef`` x the cloning loss, minimised.

    It takes as many minibatch steps (of PPO's batch size, drawn with replacement from
    ``data``) as the update took, through PPO's own optimizer and gradient clipping, so ``coef``
    weighs the term against PPO's loss. Observations are scaled with the current VecNormalize
    statistics at each step. ``start``: the end of a critic-only warm-up, when the actor
    begins to learn. ``threads``: torch's thread count for these steps (None: as set), restored
    after them; the weights do not depend on it. Logs ``train/bc_loss`` (the unweighted loss).
    """

    def __init__(self, data: Demonstrations, coef: float, start: int, seed: int, threads: int | None = None) -> None:
        super().__init__()
        if coef <= 0.0 or not np.isfinite(coef):
            raise ValueError(f"the cloning term's weight must be a positive number, got {coef}")
        if not len(data):
            raise ValueError("the cloning term needs demonstrations; run a warm start first")
        if threads is not None and threads < 1:
            raise ValueError(f"the cloning term's torch threads must be >= 1 (or None: as set), got {threads}")
        self.coef, self.start, self.threads = coef, start, threads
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
        before = torch.get_num_threads()
        torch.set_num_threads(self.threads or before)
        try:
            self._minimise(ppo.n_epochs * -(-ppo.n_steps * ppo.n_envs // ppo.batch_size))
        finally:
            torch.set_num_threads(before)

    def _minimise(self, batches: int) -> None:
        ppo, policy = self.model, self.model.policy
        normalizer = normalizer_of(ppo)
        losses = []
        policy.set_training_mode(True)
        for _ in range(batches):
            index = self.rng.integers(len(self.observations), size=ppo.batch_size)
            loss = cloning_loss(
                policy,
                torch.as_tensor(scaled(normalizer, self.observations[index]), device=policy.device),
                torch.as_tensor(self.labels[index], device=policy.device),
                torch.as_tensor(self.weights[index], device=policy.device),
            )
            policy.optimizer.zero_grad()
            (self.coef * loss).backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), ppo.max_grad_norm)
            adam_step(policy.optimizer)
            losses.append(loss.item())
        policy.set_training_mode(False)
        self.logger.record("train/bc_loss", float(np.mean(losses)))
