"""A Gaussian-mixture actor for SB3's PPO on Box actions.

:class:`MixtureGaussianDistribution` is K diagonal Gaussians with state-dependent means and mixture
logits and state-independent log standard deviations per component (as SB3's DiagGaussian has per
action). Its deterministic action is the mean of the most probable component, so where the
demonstrations hold two distinct actions for alike states (turn left or right round an obstacle)
the actor picks one instead of averaging them. :class:`MixturePolicy` is SB3's ``ActorCriticPolicy``
with this distribution; everything else (networks, feature extractors, initialisation, optimizer)
is SB3's. Entropy has no closed form: ``entropy()`` returns None and PPO then uses its sample
estimate (the negative log-probability of the sampled actions).
"""

from __future__ import annotations

import math
from typing import Any

import torch
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


class MixtureGaussianDistribution(DiagGaussianDistribution):
    """K diagonal Gaussians over ``action_dim`` actions, weighted by state-dependent logits.

    The action net's output per state is K means of ``action_dim`` then K logits. A subclass of
    DiagGaussian so that SB3's policies build and call it as theirs (``proba_distribution_net``,
    ``proba_distribution(mean_actions, log_std)``).
    """

    def __init__(self, action_dim: int, n_components: int = 2) -> None:
        if n_components < 1:
            raise ValueError(f"a mixture needs n_components >= 1, got {n_components}")
        super().__init__(action_dim)
        self.n_components = n_components
        self.means: torch.Tensor | None = None
        self.log_std: torch.Tensor | None = None
        self.logits: torch.Tensor | None = None

    def proba_distribution_net(self, latent_dim: int, log_std_init: float = 0.0) -> tuple[nn.Module, nn.Parameter]:
        """The action head (latent -> K means and K logits) and the (K, action_dim) log standard deviations."""
        k, a = self.n_components, self.action_dim
        log_std = nn.Parameter(torch.full((k, a), float(log_std_init)), requires_grad=True)
        return nn.Linear(latent_dim, k * a + k), log_std

    def proba_distribution(self, mean_actions: torch.Tensor, log_std: torch.Tensor) -> MixtureGaussianDistribution:
        """Set the distribution from the action head's (B, K*A + K) output and the log standard deviations."""
        k, a = self.n_components, self.action_dim
        self.means = mean_actions[:, : k * a].reshape(-1, k, a)
        self.logits = mean_actions[:, k * a :]
        self.log_std = log_std
        return self

    def _component_log_probs(self, actions: torch.Tensor) -> torch.Tensor:
        """(B, K): log weight plus log density of each component at ``actions`` (B, A)."""
        z = (actions.unsqueeze(1) - self.means) * torch.exp(-self.log_std)
        density = (-0.5 * z.square() - self.log_std - LOG_SQRT_2PI).sum(dim=-1)
        return torch.log_softmax(self.logits, dim=-1) + density

    def log_prob(self, actions: torch.Tensor) -> torch.Tensor:
        """(B,) log-probability of (B, A) actions: log-sum-exp over the components."""
        return torch.logsumexp(self._component_log_probs(actions), dim=-1)

    def entropy(self) -> None:
        """No closed form; PPO falls back to its sample estimate."""
        return None

    def _pick(self, component: torch.Tensor) -> torch.Tensor:
        return self.means[torch.arange(len(component)), component]

    def sample(self) -> torch.Tensor:
        """(B, A): a component drawn by its weight, then its Gaussian (torch's global generator)."""
        component = torch.distributions.Categorical(logits=self.logits).sample()
        std = torch.exp(self.log_std)[component]
        return self._pick(component) + std * torch.randn_like(std)

    def mode(self) -> torch.Tensor:
        """(B, A): the mean of the most probable component."""
        return self._pick(self.logits.argmax(dim=-1))

    def actions_from_params(
        self, mean_actions: torch.Tensor, log_std: torch.Tensor, deterministic: bool = False
    ) -> torch.Tensor:
        self.proba_distribution(mean_actions, log_std)
        return self.get_actions(deterministic=deterministic)

    def log_prob_from_params(
        self, mean_actions: torch.Tensor, log_std: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        actions = self.actions_from_params(mean_actions, log_std)
        return actions, self.log_prob(actions)


class MixturePolicy(ActorCriticPolicy):
    """SB3's actor-critic with a :class:`MixtureGaussianDistribution` of ``n_components`` over Box actions.

    Raises:
        ValueError: the action space is not a flat Box, or ``n_components`` < 1.
    """

    def __init__(
        self, observation_space: Any, action_space: Any, lr_schedule: Any, n_components: int = 2, **kwargs: Any
    ) -> None:
        from gymnasium import spaces

        if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1:
            raise ValueError(f"MixturePolicy needs a flat Box action space, got {action_space}")
        if kwargs.get("use_sde"):
            raise ValueError("MixturePolicy does not take use_sde")
        self.n_components = n_components
        self._mixture = MixtureGaussianDistribution(int(action_space.shape[0]), n_components)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        self.action_dist = self._mixture
        super()._build(lr_schedule)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "n_components": self.n_components}


POLICY_CLASSES: dict[str, type[ActorCriticPolicy]] = {"MixturePolicy": MixturePolicy}
"""Policy classes a recipe may name in its ``policy`` entry, beside SB3's own names."""
