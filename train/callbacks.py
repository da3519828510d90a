"""Training callbacks of ``train.ppo``: kill-safe checkpoints and evaluation history, milestones, critic warm-up.

Every file a callback writes goes through ``mca_gym.io``'s atomic writes, so a kill at any
moment leaves the previous version or the new one, never a truncated file.
"""

from __future__ import annotations

import collections
import io
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from mca_gym.baselines.ppo import PPOPolicy, save_ppo
from mca_gym.train.cloning import normalizer_of
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Figure

from mca_gym.evaluation import EpisodeRecord, has_controller_facts, run_episodes
from mca_gym.io import atomic_write_bytes, atomic_write_json
from mca_gym.metrics import EpisodeMetrics, summarize

FIGURE_EPISODES = 3
"""Evaluation episodes drawn in each evaluation's ``eval/trajectories`` figure."""
HISTORY_KEYS = ("timesteps", "results", "ep_lengths", "successes")
"""Arrays of ``evaluations.npz`` (SB3's layout)."""
EVALUATION_WORLDS = 64
"""Evaluation episodes run at once (fewer if there are fewer episodes)."""
EXCEPT_IMAGES = ("stdout", "log", "json", "csv")
"""Logger outputs that cannot show a figure (TensorBoard's can)."""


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


class Evaluation(BaseCallback):
    """The deterministic policy on held-apart episodes every ``freq`` total steps, N worlds at once.

    The episodes are ``mca_gym.evaluation.run_episodes``'s (the loop of ``train.evaluate``) on
    ``env_id`` with ``env_kwargs``, seeds ``first_seed`` to ``first_seed + episodes - 1``, the same
    at every evaluation, ``worlds`` at a time; the policy sees observations as in training (the
    training VecNormalize's statistics, not updated). Logged under ``eval/``: SB3's
    ``mean_reward``, ``mean_ep_length`` and ``success_rate``, the project's metrics
    (:func:`log_metrics`, from ``mca_gym.metrics.summarize``) and a figure of the first
    :data:`FIGURE_EPISODES` episodes; the history goes to ``path`` (SB3's ``evaluations.npz``
    layout) atomically. A run shorter than ``freq`` is evaluated once at its end. ``at_start``:
    also evaluate the policy training starts from (step 0, before the first rollout), unless the
    history already holds an evaluation.

    ``history``: the arrays of an earlier ``evaluations.npz`` of the same run (a resume), kept
    up to the checkpoint the run resumed from.
    """

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict[str, Any],
        first_seed: int,
        path: Path,
        freq: int,
        episodes: int,
        history: dict[str, np.ndarray],
        at_start: bool = False,
        worlds: int = EVALUATION_WORLDS,
    ) -> None:
        super().__init__()
        self.env_id, self.env_kwargs, self.worlds = env_id, env_kwargs, min(worlds, episodes)
        self.seeds = [first_seed + j for j in range(episodes)]
        self.path, self.every, self.at_start = path, freq, at_start
        self.evaluations_timesteps = [int(t) for t in history.get("timesteps", [])]
        self.evaluations_results = [list(r) for r in history.get("results", [])]
        self.evaluations_length = [list(n) for n in history.get("ep_lengths", [])]
        self.evaluations_successes = [list(s) for s in history.get("successes", [])]
        self.done = self.evaluations_timesteps[-1] // freq if self.evaluations_timesteps else 0
        self._envs: Any = None

    def _on_training_start(self) -> None:
        if self.at_start and not self.evaluations_timesteps:
            self.done = -1
            self._on_step()

    def _on_training_end(self) -> None:
        if not any(self.evaluations_timesteps):  # none after step 0: a run shorter than one interval still gets one
            self.done = -1
            self._on_step()

    def _on_step(self) -> bool:
        if self.num_timesteps // self.every <= self.done:
            return True
        self.done = self.num_timesteps // self.every
        self.evaluate()
        return True

    def evaluate(self) -> list[EpisodeRecord]:
        """Run, log and record one evaluation of the current policy; returns its episode records."""
        if self._envs is None:
            self._envs = gym.make_vec(self.env_id, num_envs=self.worlds, autoreset_mode="Disabled", **self.env_kwargs)
        records = run_episodes(self._envs, PPOPolicy(self.model, normalizer_of(self.model)), self.seeds)
        returns = [r.episode_return for r in records]
        lengths = [r.metrics.steps for r in records]
        successes = [bool(r.metrics.success) for r in records]
        self.evaluations_timesteps.append(self.num_timesteps)
        self.evaluations_results.append(returns)
        self.evaluations_length.append(lengths)
        self.evaluations_successes.append(successes)
        buffer = io.BytesIO()
        np.savez(
            buffer,
            timesteps=self.evaluations_timesteps,
            results=self.evaluations_results,
            ep_lengths=self.evaluations_length,
            successes=self.evaluations_successes,
        )
        atomic_write_bytes(self.path, buffer.getvalue())
        self.logger.record("eval/mean_reward", float(np.mean(returns)))
        self.logger.record("eval/mean_ep_length", float(np.mean(lengths)))
        log_metrics(self.logger, "eval", [r.metrics for r in records], has_controller_facts(records))
        from mca_gym.figures import episodes_figure  # matplotlib, when a figure is drawn

        drawn = [(r.scenario, r.trajectory, _outcome(r.metrics)) for r in records[:FIGURE_EPISODES]]
        self.logger.record("eval/trajectories", Figure(episodes_figure(drawn), close=True), exclude=EXCEPT_IMAGES)
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        return records

    def close(self) -> None:
        """Close the evaluation worlds (made at the first evaluation)."""
        if self._envs is not None:
            self._envs.close()
            self._envs = None


def _outcome(metrics: EpisodeMetrics) -> str:
    for key, name in (("success", "success"), ("collision", "collision"), ("out_of_bounds", "left the arena")):
        if getattr(metrics, key):
            return name
    return "timeout"


def log_metrics(logger: Any, prefix: str, episodes: list[EpisodeMetrics], switches: bool) -> None:
    """The episodes' rates, path ratio, SPL, clearance and switches under ``prefix/``.

    Success, collision, out-of-bounds and timeout rates, path ratio mean and p95, SPL, mean
    minimum clearance and, where the policy reports its controllers (``switches``), switches
    per episode and per avoided obstacle: ``mca_gym.metrics.summarize`` of the episodes' metrics.
    """
    row = summarize(episodes)
    for name in ("success", "collision", "out_of_bounds", "timeout"):
        logger.record(f"{prefix}/{name}_rate", row[f"{name}_pct"] / 100.0)
    if np.isfinite(row["path_ratio_mean"]):
        logger.record(f"{prefix}/path_ratio_mean", row["path_ratio_mean"])
        logger.record(f"{prefix}/path_ratio_p95", row["path_ratio_p95"])
    logger.record(f"{prefix}/spl", row["spl"])
    logger.record(f"{prefix}/min_clearance_mean", row["min_clearance_mean"])
    if switches:
        logger.record(f"{prefix}/switches_mean", row["switches_mean"])
        logger.record(f"{prefix}/switches_per_obstacle_mean", row["switches_per_obstacle_mean"])


def read_history(path: Path, up_to: int) -> dict[str, np.ndarray]:
    """The evaluations of ``path`` at steps <= ``up_to`` (those after a checkpoint are redone on resume)."""
    if not path.exists():
        return {}
    with np.load(path) as data:
        keep = data["timesteps"] <= up_to
        return {k: data[k][keep] for k in HISTORY_KEYS if k in data}


class RolloutOutcomes(BaseCallback):
    """``rollout/collision_rate`` and ``rollout/out_of_bounds_rate`` over the last ``window`` training episodes.

    SB3 itself logs ``rollout/success_rate`` from the envs' ``is_success``.
    """

    def __init__(self, window: int = 100) -> None:
        super().__init__()
        self.outcomes: collections.deque[tuple[bool, bool]] = collections.deque(maxlen=window)

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if done:
                self.outcomes.append((bool(info.get("collision", False)), bool(info.get("out_of_bounds", False))))
        return True

    def _on_rollout_end(self) -> None:
        if self.outcomes:
            collisions, outside = np.array(self.outcomes, dtype=float).T
            self.logger.record("rollout/collision_rate", float(collisions.mean()))
            self.logger.record("rollout/out_of_bounds_rate", float(outside.mean()))


class Milestone(BaseCallback):
    """Records when the evaluation success rate first reaches ``target``."""

    def __init__(self, evaluator: Evaluation, path: Path, start: float, target: float = 0.95) -> None:
        """``start``: ``time.time()`` when the run began, so a warm start counts in the wall time."""
        super().__init__()
        self.evaluator, self.path, self.target, self.start = evaluator, path, target, start
        self.reached = path.exists()  # a resumed run keeps its first milestone

    def _on_training_start(self) -> None:
        self._on_step()  # an evaluation at step 0 (``Evaluation(at_start=True)``) may already reach it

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
        """What the actor's output depends on: its layers, its feature extractor (shared or not), log_std."""
        policy = self.model.policy
        params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
        params += (
            policy.features_extractor.parameters()
            if policy.share_features_extractor
            else policy.pi_features_extractor.parameters()
        )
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

    def _on_training_end(self) -> None:
        # the last update has no rollout after it: release the actor as the next rollout would, so
        # a cloning step after that update (a callback after this one) can move it
        self._on_rollout_start()

    def _on_step(self) -> bool:
        return True
