"""Training callbacks of ``train.ppo``: kill-safe checkpoints and evaluation history, milestones, critic warm-up.

Every file a callback writes goes through ``mca_gym.io``'s atomic writes, so a kill at any
moment leaves the previous version or the new one, never a truncated file.
"""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from mca_gym.baselines.ppo import save_ppo
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from mca_gym.io import atomic_write_bytes, atomic_write_json

HISTORY_KEYS = ("timesteps", "results", "ep_lengths", "successes")
"""Arrays of ``evaluations.npz`` (SB3's layout)."""


class Checkpoint(BaseCallback):
    """Saves the model every ``freq`` steps, between updates, as one self-contained zip (``baselines.ppo.save_ppo``).

    Taken at the start of a rollout, a checkpoint holds the policy after a complete update and
    the step count it was trained on, so a resumed run repeats no update and skips none.
    """

    def __init__(self, folder: Path, freq: int, manifest: dict[str, Any], last: int = 0) -> None:
        super().__init__()
        self.folder, self.freq, self.manifest, self.last = folder, freq, manifest, last

    def _on_rollout_start(self) -> None:
        if self.num_timesteps - self.last >= self.freq:
            self.last = self.num_timesteps
            save_ppo(self.model, self.folder / f"model_{self.num_timesteps}.zip", self.manifest)

    def _on_step(self) -> bool:
        return True


class Evaluation(EvalCallback):
    """SB3's ``EvalCallback`` every ``freq`` total steps, its history written atomically to ``path``.

    ``history``: the arrays of an earlier ``evaluations.npz`` of the same run (a resume), kept
    up to the checkpoint the run resumed from.
    """

    def __init__(self, eval_env: Any, path: Path, freq: int, episodes: int, history: dict[str, np.ndarray]) -> None:
        super().__init__(eval_env, n_eval_episodes=episodes, eval_freq=1, log_path=None, deterministic=True, verbose=0)
        self.path, self.every = path, freq
        self.evaluations_timesteps = [int(t) for t in history.get("timesteps", [])]
        self.evaluations_results = [list(r) for r in history.get("results", [])]
        self.evaluations_length = [list(n) for n in history.get("ep_lengths", [])]
        self.evaluations_successes = [list(s) for s in history.get("successes", [])]
        self.done = self.evaluations_timesteps[-1] // freq if self.evaluations_timesteps else 0

    def _on_step(self) -> bool:
        if self.num_timesteps // self.every <= self.done:
            return True
        self.done = self.num_timesteps // self.every
        self.log_path = io.BytesIO()  # SB3 writes its npz here; it reaches the disk atomically
        keep_going = super()._on_step()
        atomic_write_bytes(self.path, self.log_path.getvalue())
        self.log_path = None
        return keep_going


def read_history(path: Path, up_to: int) -> dict[str, np.ndarray]:
    """The evaluations of ``path`` at steps <= ``up_to`` (those after a checkpoint are redone on resume)."""
    if not path.exists():
        return {}
    with np.load(path) as data:
        keep = data["timesteps"] <= up_to
        return {k: data[k][keep] for k in HISTORY_KEYS if k in data}


class Milestone(BaseCallback):
    """Records when the evaluation success rate first reaches ``target``."""

    def __init__(self, evaluator: EvalCallback, path: Path, start: float, target: float = 0.95) -> None:
        """``start``: ``time.time()`` when the run began, so a warm start counts in the wall time."""
        super().__init__()
        self.evaluator, self.path, self.target, self.start = evaluator, path, target, start
        self.reached = path.exists()  # a resumed run keeps its first milestone

    def _on_step(self) -> bool:
        successes = self.evaluator.evaluations_successes
        if not self.reached and successes and np.mean(successes[-1]) >= self.target:
            self.reached = True
            atomic_write_json(
                self.path,
                {"success_target": self.target, "steps": self.num_timesteps, "wall_seconds": time.time() - self.start},
            )
        return True


class FrozenActor(BaseCallback):
    """Trains only the critic for the first ``steps`` steps: the actor's parameters get no gradient.

    After a warm start the actor is good and the critic is random; PPO's first advantages are then
    noise, and updating the actor on them erodes what it cloned.
    """

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = steps

    def _actor_parameters(self) -> list[Any]:
        policy = self.model.policy
        params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
        if isinstance(getattr(policy, "log_std", None), torch.nn.Parameter):
            params.append(policy.log_std)
        return params

    def _set_frozen(self, frozen: bool) -> None:
        for p in self._actor_parameters():
            p.requires_grad_(not frozen)

    def _on_training_start(self) -> None:
        self._set_frozen(self.steps > self.num_timesteps)

    def _on_rollout_start(self) -> None:
        if self.steps and self.num_timesteps >= self.steps:
            self._set_frozen(False)
            self.steps = 0

    def _on_step(self) -> bool:
        return True
