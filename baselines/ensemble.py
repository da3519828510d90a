"""Several trained PPO policies of one task acting as one, behind the ``predict`` contract.

Members are PPO models trained on the same task with different seeds; each normalises its own
observations (:class:`mca_gym.baselines.ppo.PPOPolicy`). The vote depends on the action space:

* ``Discrete`` (the supervisor task, the controller to run): **soft vote**: the mean of the
  members' action probabilities, then its most probable action (ties: the lower index);
* ``Box`` (the flat task, (v, w)): the **medoid**: per env, the action of the member whose
  deterministic action is nearest, in summed Euclidean distance, to the others' (ties: the
  earlier member). Averaging the actions instead would drive between two members that pass an
  obstacle on opposite sides; the medoid takes the side most members take. It needs at least three
  members (with two, the earlier one would always win).

The ensemble acts deterministically only: each member's deterministic action (or probabilities)
enters the vote. Name it ``ppo-ensemble:A.zip,B.zip,C.zip`` or ``ppo-supervisor-ensemble:...``
(``mca_gym.baselines.make_policy``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from mca_gym.baselines.ppo import PPOPolicy, load_ppo, padded, spaces_match


class EnsemblePolicy:
    """A soft vote (Discrete) or the medoid action (Box) of several PPO policies of one task."""

    def __init__(self, members: Sequence[PPOPolicy]) -> None:
        """``members``: loaded policies with equal observation and action spaces.

        Raises:
            ValueError: fewer than two members (three for a Box action), or members of other tasks.
        """
        members = list(members)
        if len(members) < 2:
            raise ValueError(f"an ensemble needs at least 2 members, got {len(members)}")
        first = members[0].model
        for k, member in enumerate(members[1:], start=1):
            for name in ("observation_space", "action_space"):
                ours, theirs = getattr(first, name), getattr(member.model, name)
                if not spaces_match(ours, theirs):
                    raise ValueError(
                        f"ensemble member {k} has {name} {theirs}, member 0 has {ours}: "
                        "every member must be trained on the same task"
                    )
        self.discrete = hasattr(first.action_space, "n")
        if not self.discrete and len(members) < 3:
            raise ValueError(
                f"an ensemble of continuous-action policies votes by the medoid and needs at least 3 members, "
                f"got {len(members)}"
            )
        self.members = members

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if not deterministic:
            raise ValueError("EnsemblePolicy acts deterministically only; call predict with deterministic=True")
        obs = np.asarray(observation, dtype=np.float32)
        batch = np.atleast_2d(obs)
        actions = self.vote(batch)
        return (actions if obs.ndim == 2 else actions[0]), state

    def vote(self, obs: np.ndarray) -> np.ndarray:
        """The ensemble's actions for a batch of observations (N, D): (N,) ints or (N, A) floats."""
        if self.discrete:
            probabilities = np.mean([_probabilities(member, obs) for member in self.members], axis=0)
            return np.argmax(probabilities, axis=1)
        actions = np.stack([member.predict(obs, deterministic=True)[0] for member in self.members])  # (M, N, A)
        distances = np.linalg.norm(actions[:, None] - actions[None, :], axis=-1).sum(axis=1)  # (M, N)
        chosen = np.argmin(distances, axis=0)  # the earliest member on ties
        return actions[chosen, np.arange(obs.shape[0])]


def _probabilities(member: PPOPolicy, obs: np.ndarray) -> np.ndarray:
    """(N, n) action probabilities of a Discrete-action PPO member on raw observations (N, D)."""
    import torch

    policy = member.model.policy
    with torch.no_grad():
        batch, n = padded(member.scaled(obs))
        tensor, _ = policy.obs_to_tensor(batch)
        return policy.get_distribution(tensor).distribution.probs.cpu().numpy()[:n]


def load_ensemble(paths: Sequence[str | Path], env: Any | None = None) -> EnsemblePolicy:
    """Load each model zip with :func:`load_ppo` (checked against ``env``) and combine them."""
    return EnsemblePolicy([load_ppo(path, env=env) for path in paths])
