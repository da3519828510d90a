"""Trained PPO policies behind the ``predict`` contract, with their observation normalisation.

``load_ppo(path)`` reads a model zip written by ``python -m train.ppo`` and, beside it,
``{stem}_vecnormalize.pkl`` when the run normalised observations. The shipped models live in
``baselines/models/`` (see ``TRAINING.md`` there for how they were trained).
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

MODELS = Path(__file__).parent / "models"
SHIPPED = {"ppo": MODELS / "ppo_flat.zip", "ppo-supervisor": MODELS / "ppo_supervisor.zip"}
"""Registry name -> shipped model zip."""


class PPOPolicy:
    """A loaded SB3 PPO model that normalises observations as it was trained to see them."""

    def __init__(self, model: Any, normalizer: Any | None) -> None:
        self.model = model
        self.normalizer = normalizer

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs).astype(np.float32)
        action, state = self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        return action, state


def load_ppo(path: str | Path, device: str = "cpu", env: Any | None = None) -> PPOPolicy:
    """Load a PPO zip and its normalisation statistics; with ``env``, check the model fits it.

    Raises:
        FileNotFoundError: the zip is missing; the message says how to train or fetch one.
        ValueError: the model's observation or action space is not ``env``'s (trained on another
            task or observation layout).
    """
    from stable_baselines3 import PPO

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"PPO model {path} does not exist; train one with `python -m train.ppo --env-id ...` "
            "and pass its model.zip, or restore the shipped models in baselines/models/"
        )
    model = PPO.load(path, device=device)
    if env is not None:
        for name in ("observation_space", "action_space"):
            ours, theirs = getattr(model, name), getattr(env, f"single_{name}", getattr(env, name))
            if ours.shape != theirs.shape or type(ours) is not type(theirs):
                raise ValueError(
                    f"PPO model {path} was trained with {name} {ours}, but the env has {theirs}; "
                    "evaluate it on the task it was trained on, or retrain it with python -m train.ppo"
                )
    stats = path.with_name(path.stem + "_vecnormalize.pkl")
    normalizer = pickle.loads(stats.read_bytes()) if stats.exists() else None
    return PPOPolicy(model, normalizer)
