"""Run folders of ``train.ppo``: the model files, the warm start's demonstrations, and what ``--resume`` reopens.

A run folder holds ``config.yaml`` (the run's options, written once), ``model.zip`` and
``checkpoints/model_{steps}.zip`` (each one self-contained zip, ``baselines.ppo.save_ppo``),
``evaluations.npz`` and, with a cloning term, ``demonstrations.npz``; all written atomically.
"""

from __future__ import annotations

import io
import typing
from dataclasses import fields, is_dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mca_gym.baselines.ppo import read_manifest, save_ppo
from mca_gym.train.imitation import Demonstrations

from mca_gym.io import atomic_write_bytes, remove_stale_temporaries


def save_run(model: Any, folder: Path, name: str, env_id: str) -> Path:
    """Atomically write ``folder/name.zip``: the model with its normalisation statistics inside."""
    return save_ppo(model, folder / f"{name}.zip", {"env_id": env_id})


def open_run(args: Any) -> tuple[Path, Any, Path]:
    """(run folder, the run's own options with this call's overrides, its latest checkpoint) for ``--resume``."""
    target = Path(args.resume)
    if not target.exists():
        raise SystemExit(f"--resume {target}: no such run folder or checkpoint")
    run = target if target.is_dir() else target.parent
    if run.name == "checkpoints":
        run = run.parent
    config_path = run / "config.yaml"
    if not config_path.is_file():
        raise SystemExit(f"--resume {target}: {run} is not a train.ppo run folder (it has no config.yaml)")
    config = yaml.safe_load(config_path.read_text())
    saved = config.get("args", {})
    if not isinstance(saved.get("seed"), int) or any(k.startswith("bc_") for k in saved):  # before WarmStart
        raise SystemExit(f"--resume {target}: {config_path} was written by an older train.ppo; start a new run")
    cls = type(args)
    hints = typing.get_type_hints(cls)
    restored = {}
    for f in fields(cls):
        if f.name in saved:
            value, hint = saved[f.name], hints[f.name]
            is_path = hint is Path or Path in typing.get_args(hint)
            if is_dataclass(hint) and isinstance(value, dict):  # a nested config (the warm start)
                value = hint(**value)
            restored[f.name] = Path(value) if is_path and value is not None else value
    resumed = replace(
        cls(**restored),
        total_timesteps=args.total_timesteps or config["total_timesteps"],
        progress=args.progress,
        device=args.device,
        critic_thread=args.critic_thread,
        resume=target,
    )
    for folder in (run, run / "checkpoints"):
        if folder.is_dir():
            remove_stale_temporaries(folder, every_file=True)
    candidates = []
    for path in [run / "model.zip", *sorted((run / "checkpoints").glob("model_*.zip"))]:
        if path.is_file():
            try:
                manifest, _ = read_manifest(path)
            except ValueError as err:
                print(f"skipping {path}: {err}")
                continue
            if manifest is not None:
                candidates.append((int(manifest["num_timesteps"]), path))
    if not candidates:
        raise SystemExit(f"--resume {target}: the run has no complete checkpoint yet; start it again")
    return run, resumed, max(candidates)[1]


def save_demonstrations(path: Path, demonstrations: Demonstrations) -> None:
    """Atomically keep the fitted pairs of a warm start (raw observations, labels, weights)."""
    observations, labels, weights = demonstrations.training_set()
    buffer = io.BytesIO()
    np.savez(buffer, observations=observations, labels=labels, weights=weights)
    atomic_write_bytes(path, buffer.getvalue())


def load_demonstrations(path: Path) -> Demonstrations:
    """The pairs :func:`save_demonstrations` kept."""
    if not path.is_file():
        raise SystemExit(
            f"{path} is missing: the cloning term (--warm-start.coef) needs the warm start's demonstrations"
        )
    with np.load(path) as data:
        return Demonstrations(list(data["observations"]), list(data["labels"]), list(data["weights"]))
