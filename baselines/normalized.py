"""Observation normalisation inside an SB3 policy, so plain ``PPO.load`` acts on the env's own observations.

A model trained under ``VecNormalize`` expects ``clip((obs - mean) / sqrt(var + epsilon), -clip, clip)``.
:class:`NormalizedFlatten` is SB3's ``FlattenExtractor`` with that step first, its statistics fixed
in the policy's kwargs (saved in the zip), and :func:`fold_statistics` rewrites such a model so the
statistics live in its policy instead of beside it::

    python -m mca_gym.baselines.normalized baselines/models/ppo_flat.zip   # in place, atomically

The rewritten file has no ``vecnormalize.pkl`` and its manifest says ``normalized: false``; its
weights are the original ones, so it acts as before up to float32 rounding of the normalisation.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from mca_gym.baselines.ppo import read_manifest, save_ppo
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from mca_gym.cli import refusals_as_messages


class NormalizedFlatten(BaseFeaturesExtractor):
    """``clip((obs - mean) / sqrt(var + epsilon), -clip, clip)``, flattened (VecNormalize's observation step)."""

    def __init__(
        self, observation_space: gym.spaces.Box, mean: list[float], var: list[float], epsilon: float, clip: float
    ):
        super().__init__(observation_space, int(np.prod(observation_space.shape)))
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32), persistent=False)
        self.register_buffer(
            "scale", torch.as_tensor(1.0 / np.sqrt(np.asarray(var) + epsilon), dtype=torch.float32), persistent=False
        )
        self.clip = float(clip)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        x = torch.flatten(observations, start_dim=1)
        return torch.clamp((x - self.mean) * self.scale, -self.clip, self.clip)


def fold_statistics(source: str | Path, target: str | Path | None = None) -> Path:
    """Rewrite a normalised PPO zip with its statistics inside the policy; returns the written path."""
    source = Path(source)
    manifest, statistics = read_manifest(source)
    if statistics is None:
        raise ValueError(f"{source} holds no normalisation statistics: nothing to fold")
    model = PPO.load(source, device="cpu")
    kwargs: dict[str, Any] = dict(model.policy_kwargs)
    # by its importable name (run as a script, this module is __main__, whose classes pickle by value)
    from mca_gym.baselines.normalized import NormalizedFlatten as extractor

    kwargs["features_extractor_class"] = extractor
    kwargs["features_extractor_kwargs"] = {
        "mean": statistics.obs_rms.mean.tolist(),
        "var": statistics.obs_rms.var.tolist(),
        "epsilon": float(statistics.epsilon),
        "clip": float(statistics.clip_obs),
    }
    env_id = (manifest or {}).get("env_id", "MCA-LimitCycle-v0")
    import mca_gym  # noqa: F401  (registers the ids)

    folded = PPO("MlpPolicy", gym.make(env_id), policy_kwargs=kwargs, device="cpu", seed=0, verbose=0)
    folded.policy.load_state_dict(model.policy.state_dict())
    folded.num_timesteps = model.num_timesteps
    return save_ppo(folded, target or source, {"env_id": env_id, "folded_from_vecnormalize": True})


def main() -> None:
    """Command line: fold the statistics of one model zip."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", type=Path, help="a PPO zip trained under VecNormalize (rewritten in place)")
    parser.add_argument("--out", type=Path, default=None, help="write here instead of in place")
    args = parser.parse_args()
    with refusals_as_messages():
        print(fold_statistics(args.model, args.out))


if __name__ == "__main__":
    main()
