"""SB3's PPO with the critic's half of each minibatch step on a second thread, to the same weights.

PPO's update is mostly the forward and backward passes of two networks that share nothing but the
observation: the actor (SB3's ``mlp_extractor.policy_net``, ``action_net`` and ``log_std``) and the
critic (``mlp_extractor.value_net`` and ``value_net``). :class:`ParallelCriticPPO` runs the
critic's half of each minibatch step (forward pass, value loss, backward pass, its share of
gradient clipping and of Adam's step) on a second Python thread while the actor's half runs on the
calling one; in rollouts, the critic's forward pass runs there beside the actor's. torch releases
the GIL inside its kernels, so with one intra-op thread each the two halves use two cores.

The weights are those of SB3's ``PPO.train`` to the bit (tests hold the two together):

- every kernel runs as it would in one thread, on one thread, on the same inputs;
- the networks have disjoint parameters, so each parameter's gradient comes from one half alone:
  ``(policy_loss + ent_coef * entropy_loss).backward()`` and ``(vf_coef * value_loss).backward()``
  give each parameter what SB3's one ``loss.backward()`` of their sum gives it;
- clipping uses torch's total norm (the norm of the per-parameter norms stacked in
  ``parameters()`` order) and factor, and Adam's arithmetic is elementwise per parameter, so two
  Adam instances over the halves, sharing the policy optimizer's state and hyperparameters, make
  its step (:class:`SplitStep`); :func:`adam_step` takes each half's step with torch's kernels in
  fewer Python calls.

Where the split would not hold, :meth:`ParallelCriticPPO.train` is SB3's own (:func:`splittable`);
with an optimizer other than one plain Adam group, only the clipping and the step are SB3's.
"""

from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from mca_gym.train.adam import adam_step
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

ACTOR, CRITIC = 0, 1
"""The two halves of a minibatch step (indices into :class:`SplitStep`'s optimizers)."""
SPLIT_ROLLOUT_ENVS = 64
"""Rollouts split the forward pass from this many envs on: the recipe's [256, 256] networks on 2
cores took 0.75-0.95x SB3's time per pass at 1-32 rows, 1.18x faster at 64 and 1.61x at 256."""


def splittable(policy: Any) -> bool:
    """Whether ``policy``'s actor and critic share no parameter and SB3's ``evaluate_actions`` is its own.

    That is: an ``ActorCriticPolicy`` on the CPU that does not override ``evaluate_actions``, whose
    feature extractor is either not shared or has no parameters (SB3's ``FlattenExtractor``).
    """
    if not isinstance(policy, ActorCriticPolicy) or policy.device.type != "cpu":
        return False
    if type(policy).evaluate_actions is not ActorCriticPolicy.evaluate_actions:
        return False
    return not policy.share_features_extractor or not any(True for _ in policy.features_extractor.parameters())


def critic_parameters(policy: ActorCriticPolicy) -> list[torch.nn.Parameter]:
    """The critic's parameters: its layers and value head, and its own feature extractor if not shared."""
    params = [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]
    if not policy.share_features_extractor:
        params += list(policy.vf_features_extractor.parameters())
    return params


class SplitStep:
    """``clip_grad_norm_(policy.parameters(), max_norm)`` then ``optimizer.step()``, in two halves.

    :meth:`measure` (each half, once its backward pass is done), :meth:`clip_factor` (once both
    are), then :meth:`step` (each half; the two may run at once).
    """

    def __init__(self, policy: ActorCriticPolicy) -> None:
        critic = {id(p) for p in critic_parameters(policy)}
        self.order = list(policy.parameters())
        self.main = policy.optimizer
        halves = ([p for p in self.order if id(p) not in critic], [p for p in self.order if id(p) in critic])
        # built with the optimizer's defaults; each step takes the group's current settings, which may
        # hold what Adam's constructor refuses: SB3's last update of a linear schedule that overshoots
        # its total runs at a learning rate below 0
        self.optimizers = [torch.optim.Adam(params, **self.main.defaults) for params in halves]
        for optimizer in self.optimizers:
            optimizer.state = self.main.state  # one state, keyed by parameter
        self.norms: dict[int, torch.Tensor] = {}

    @classmethod
    def of(cls, policy: ActorCriticPolicy) -> SplitStep | None:
        """The split of ``policy``'s step, or None where it would not hold (not one plain Adam group)."""
        optimizer = policy.optimizer
        if type(optimizer) is not torch.optim.Adam or len(optimizer.param_groups) != 1:
            return None
        return cls(policy)

    def _hyperparameters(self) -> dict[str, Any]:
        """The policy optimizer's current group settings (the learning rate follows SB3's schedule)."""
        return {k: v for k, v in self.main.param_groups[0].items() if k != "params"}

    def measure(self, half: int) -> None:
        """The 2-norm of each gradient of one half (``ACTOR`` or ``CRITIC``)."""
        for p in self.optimizers[half].param_groups[0]["params"]:
            if p.grad is not None:
                self.norms[id(p)] = torch.linalg.vector_norm(p.grad, 2.0)

    def clip_factor(self, max_norm: float) -> torch.Tensor:
        """The clip factor of torch, ``min(1, max_norm / (total_norm + 1e-6))`` over both halves' gradients."""
        norms = [self.norms.pop(id(p)) for p in self.order if p.grad is not None]
        total = torch.linalg.vector_norm(torch.stack(norms), 2.0)
        return torch.clamp(max_norm / (total + 1e-6), max=1.0)

    def step(self, half: int, factor: torch.Tensor) -> None:
        """Scale one half's gradients by ``factor`` and take its Adam step."""
        optimizer = self.optimizers[half]
        grads = [p.grad for p in optimizer.param_groups[0]["params"] if p.grad is not None]
        if grads:
            torch._foreach_mul_(grads, factor)
            optimizer.param_groups[0].update(self._hyperparameters())
            adam_step(optimizer)


def split_forward(
    policy: ActorCriticPolicy, worker: ThreadPoolExecutor, obs: torch.Tensor, deterministic: bool = False
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """SB3's ``ActorCriticPolicy.forward`` (actions, values, log-probabilities), the critic's pass on ``worker``.

    The same kernels on the same inputs as SB3's, so the same bits; the action is drawn on the
    calling thread, from torch's generator, as SB3 draws it.
    """
    pi_features, vf_features = _features(policy, obs)
    values = worker.submit(_values, policy, vf_features, torch.is_grad_enabled())  # grad mode is per thread
    try:
        distribution = policy._get_action_dist_from_latent(policy.mlp_extractor.forward_actor(pi_features))
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
    finally:
        value = values.result()
    return actions.reshape((-1, *policy.action_space.shape)), value, log_prob  # type: ignore[misc]


def _features(policy: ActorCriticPolicy, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(the actor's, the critic's) features of ``obs``: one tensor twice where the extractor is shared."""
    features = policy.extract_features(obs)
    return features if isinstance(features, tuple) else (features, features)


def _values(policy: ActorCriticPolicy, features: torch.Tensor, grad: bool) -> torch.Tensor:
    with torch.set_grad_enabled(grad):
        return policy.value_net(policy.mlp_extractor.forward_critic(features))


class ParallelCriticPPO(PPO):
    """SB3's PPO; each minibatch step runs the critic's half on a second thread (module docstring).

    Rollouts run the critic's forward pass on that thread too (:func:`split_forward`).

    Saves and loads as SB3's ``PPO`` (the thread is not part of the model): a model saved by one
    loads in the other.
    """

    _critic_worker: ThreadPoolExecutor | None = None

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_critic_worker"]

    def _worker(self) -> ThreadPoolExecutor:
        if self._critic_worker is None:
            self._critic_worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="critic")
        return self._critic_worker

    def collect_rollouts(self, env: Any, callback: Any, rollout_buffer: Any, n_rollout_steps: int) -> bool:
        """SB3's rollout collection, the policy's forward pass split by :func:`split_forward`.

        SB3's own where the policy is not splittable or replaces SB3's ``forward``, and with fewer
        than :data:`SPLIT_ROLLOUT_ENVS` envs (the thread's hand-over costs more than it saves).
        """
        policy = self.policy
        own = type(policy).forward is ActorCriticPolicy.forward
        if not splittable(policy) or not own or env.num_envs < SPLIT_ROLLOUT_ENVS:
            return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        policy.forward = functools.partial(split_forward, policy, self._worker())  # shadows the class's
        try:
            return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        finally:
            del policy.forward

    def train(self) -> None:
        """One PPO update from the rollout buffer: SB3's ``PPO.train``, the critic's half on a second thread.

        That thread also gathers the next minibatch from SB3's generator while the actor's half runs
        (the epoch's permutation is drawn on this thread, at the first); the same minibatches in the
        same order as SB3's loop.
        """
        if not splittable(self.policy):
            super().train()
            return
        worker = self._worker()
        policy = self.policy
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        split = SplitStep.of(policy)

        logs: dict[str, list[float]] = {"entropy": [], "pg": [], "value": [], "clip": []}
        continue_training = True
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            batches = self.rollout_buffer.get(self.batch_size)
            upcoming = next(batches, None)  # SB3 draws the epoch's permutation here, on this thread
            while upcoming is not None:
                rollout_data = upcoming
                actions = rollout_data.actions
                if isinstance(self.action_space, spaces.Discrete):
                    actions = rollout_data.actions.long().flatten()
                policy.optimizer.zero_grad()
                pi_features, vf_features = _features(policy, rollout_data.observations)
                critic = worker.submit(self._critic_half, vf_features, rollout_data, clip_range_vf, split)
                following = worker.submit(next, batches, None)  # gathered there while the actor's half runs
                try:
                    actor = self._actor_half(pi_features, actions, rollout_data, clip_range, split)
                finally:
                    value_loss, critic_loss = critic.result()  # joined before anything reads a gradient
                    upcoming = following.result()
                policy_loss, entropy_loss, clip_fraction, approx_kl_div, actor_loss = actor
                logs["pg"].append(policy_loss)
                logs["clip"].append(clip_fraction)
                logs["value"].append(value_loss)
                logs["entropy"].append(entropy_loss)
                approx_kl_divs.append(approx_kl_div)
                loss = actor_loss + critic_loss  # SB3's sum, in its order
                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break
                if split is None:
                    torch.nn.utils.clip_grad_norm_(policy.parameters(), self.max_grad_norm)
                    policy.optimizer.step()
                    continue
                factor = split.clip_factor(self.max_grad_norm)
                stepped = worker.submit(split.step, CRITIC, factor)
                try:
                    split.step(ACTOR, factor)
                finally:
                    stepped.result()
            self._n_updates += 1
            if not continue_training:
                break

        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())
        self.logger.record("train/entropy_loss", np.mean(logs["entropy"]))
        self.logger.record("train/policy_gradient_loss", np.mean(logs["pg"]))
        self.logger.record("train/value_loss", np.mean(logs["value"]))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", np.mean(logs["clip"]))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_var)
        if hasattr(policy, "log_std"):
            self.logger.record("train/std", torch.exp(policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if self.clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)

    def _actor_half(
        self, features: torch.Tensor, actions: torch.Tensor, data: Any, clip_range: float, split: SplitStep | None
    ) -> tuple[float, float, float, Any, torch.Tensor]:
        """The actor's forward pass, clipped surrogate and entropy losses, backward pass and gradient norms.

        Returns the policy-gradient loss, the entropy loss, the clip fraction, the approximate KL
        divergence and ``policy_loss + ent_coef * entropy_loss`` (detached). The backward pass is
        skipped where SB3 skips it (``target_kl`` exceeded) and while no actor parameter takes a
        gradient (``train.callbacks.FrozenActor``).
        """
        policy = self.policy
        distribution = policy._get_action_dist_from_latent(policy.mlp_extractor.forward_actor(features))
        log_prob = distribution.log_prob(actions)
        entropy = distribution.entropy()
        advantages = data.advantages
        if self.normalize_advantage and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        ratio = torch.exp(log_prob - data.old_log_prob)
        policy_loss_1 = advantages * ratio
        policy_loss_2 = advantages * torch.clamp(ratio, 1 - clip_range, 1 + clip_range)
        policy_loss = -torch.min(policy_loss_1, policy_loss_2).mean()
        clip_fraction = torch.mean((torch.abs(ratio - 1) > clip_range).float()).item()
        entropy_loss = -torch.mean(-log_prob) if entropy is None else -torch.mean(entropy)
        actor_loss = policy_loss + self.ent_coef * entropy_loss
        with torch.no_grad():
            log_ratio = log_prob - data.old_log_prob
            approx_kl_div = torch.mean((torch.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
        stops = self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl
        if actor_loss.requires_grad and not stops:
            actor_loss.backward()
            if split is not None:
                split.measure(ACTOR)
        return policy_loss.item(), entropy_loss.item(), clip_fraction, approx_kl_div, actor_loss.detach()

    def _critic_half(
        self, features: torch.Tensor, data: Any, clip_range_vf: float | None, split: SplitStep | None
    ) -> tuple[float, torch.Tensor]:
        """The critic's forward pass, value loss, backward pass and gradient norms, on the critic thread.

        Returns the value loss and ``vf_coef * value_loss`` (detached). When the actor's half stops
        the update early (``target_kl``) no optimizer step follows, so this gradient is never used.
        """
        policy = self.policy
        values = _values(policy, features, True).flatten()
        if clip_range_vf is None:
            values_pred = values
        else:
            values_pred = data.old_values + torch.clamp(values - data.old_values, -clip_range_vf, clip_range_vf)
        value_loss = F.mse_loss(data.returns, values_pred)
        weighted = self.vf_coef * value_loss
        weighted.backward()
        if split is not None:
            split.measure(CRITIC)
        return value_loss.item(), weighted.detach()
