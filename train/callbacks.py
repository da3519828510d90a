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

import numpy as np
import torch
from mca_gym.baselines.ppo import save_ppo
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from mca_gym.io import atomic_write_bytes, atomic_write_json

FIGURE_EPISODES = 3
"""Evaluation episodes drawn in each evaluation's ``eval/trajectories`` figure."""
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

    Besides SB3's ``eval/mean_reward`` and ``eval/success_rate`` it logs the project's metrics of
    the evaluation episodes under ``eval/`` (:func:`log_metrics`); a run shorter than ``freq``
    is evaluated once at its end. ``at_start``: also evaluate the policy training starts from
    (step 0, before the first rollout), unless the history already holds an evaluation.

    ``history``: the arrays of an earlier ``evaluations.npz`` of the same run (a resume), kept
    up to the checkpoint the run resumed from.
    """

    def __init__(
        self,
        eval_env: Any,
        path: Path,
        freq: int,
        episodes: int,
        history: dict[str, np.ndarray],
        at_start: bool = False,
    ) -> None:
        super().__init__(eval_env, n_eval_episodes=episodes, eval_freq=1, log_path=None, deterministic=True, verbose=0)
        self.path, self.every, self.at_start = path, freq, at_start
        self.evaluations_timesteps = [int(t) for t in history.get("timesteps", [])]
        self.evaluations_results = [list(r) for r in history.get("results", [])]
        self.evaluations_length = [list(n) for n in history.get("ep_lengths", [])]
        self.evaluations_successes = [list(s) for s in history.get("successes", [])]
        self.done = self.evaluations_timesteps[-1] // freq if self.evaluations_timesteps else 0
        self._episodes: list[dict[str, float]] = []
        self._optimal: dict[int, float] = {}
        self._paths: dict[int, tuple[Any, list[Any]]] = {}
        self._drawn: list[tuple[Any, np.ndarray, str]] = []

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        """SB3's success count, plus each finished episode's outcome for the ``eval/`` metrics."""
        super()._log_success_callback(locals_, globals_)
        i, info = locals_["i"], locals_["info"]
        if i not in self._optimal:  # the episode's first step: the env still holds its scenario
            self._optimal[i] = float(self.eval_env.get_attr("optimal_length", [i])[0])
            if len(self._drawn) < FIGURE_EPISODES:
                self._paths[i] = (self.eval_env.get_attr("scenario", [i])[0], [])
        if not locals_["done"]:  # (at done the env has already reset: its pose is the next start)
            if i in self._paths:
                self._paths[i][1].append(self.eval_env.get_attr("pose", [i])[0][:2])
            return
        if i in self._paths:
            scenario, path = self._paths.pop(i)
            self._drawn.append((scenario, np.array([scenario.start[:2], *path]), _outcome(info)))
        optimal = self._optimal.pop(i)
        success = bool(info.get("is_success", False))
        self._episodes.append(
            {
                "success": success,
                "collision": bool(info.get("collision", False)),
                "out_of_bounds": bool(info.get("out_of_bounds", False)),
                "timeout": bool(info.get("TimeLimit.truncated", False)),
                "path_ratio": info["path_length"] / optimal if success and optimal > 0 else np.nan,
                "spl": optimal / max(info["path_length"], optimal) if success and optimal > 0 else 0.0,
                "min_clearance": float(info.get("min_clearance", np.nan)),
                **({"switches": float(info["switches"])} if "switches" in info else {}),
            }
        )
        if len(self._episodes) == self.n_eval_episodes:  # before SB3 records its own and writes them
            log_metrics(self.logger, "eval", self._episodes)
            if self._drawn:
                from stable_baselines3.common.logger import Figure

                from mca_gym.figures import episodes_figure

                figure = Figure(episodes_figure(self._drawn), close=True)
                self.logger.record("eval/trajectories", figure, exclude=("stdout", "log", "json", "csv"))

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
        self._episodes, self._optimal, self._paths, self._drawn = [], {}, {}, []
        self.done = self.num_timesteps // self.every
        self.log_path = io.BytesIO()  # SB3 writes its npz here; it reaches the disk atomically
        keep_going = super()._on_step()
        atomic_write_bytes(self.path, self.log_path.getvalue())
        self.log_path = None
        return keep_going


def _outcome(info: dict[str, Any]) -> str:
    for key, name in (("is_success", "success"), ("collision", "collision"), ("out_of_bounds", "left the arena")):
        if info.get(key):
            return name
    return "timeout"


def log_metrics(logger: Any, prefix: str, episodes: list[dict[str, float]]) -> None:
    """Rates (success, collision, out of bounds, timeout), path ratio mean and p95, SPL, clearance, switches."""
    table = {k: np.array([e[k] for e in episodes if k in e], dtype=float) for k in episodes[0]}
    for name in ("success", "collision", "out_of_bounds", "timeout"):
        logger.record(f"{prefix}/{name}_rate", float(table[name].mean()))
    ratios = table["path_ratio"][np.isfinite(table["path_ratio"])]
    if len(ratios):
        logger.record(f"{prefix}/path_ratio_mean", float(ratios.mean()))
        logger.record(f"{prefix}/path_ratio_p95", float(np.percentile(ratios, 95)))
    logger.record(f"{prefix}/spl", float(table["spl"].mean()))
    logger.record(f"{prefix}/min_clearance_mean", float(np.nanmean(table["min_clearance"])))
    if "switches" in table:
        logger.record(f"{prefix}/switches_mean", float(table["switches"].mean()))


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

    def __init__(self, evaluator: EvalCallback, path: Path, start: float, target: float = 0.95) -> None:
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
