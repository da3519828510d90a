"""Run folders of ``train.ppo``: model files, demonstrations, the learning curve, and what ``--resume`` reopens.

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
from mca_gym.train.rollouts import Demonstrations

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
        torch_threads=args.torch_threads,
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


PACKAGES = ("torch", "numpy", "numba", "llvmlite", "stable-baselines3", "gymnasium", "pymunk")
"""The installed packages whose version a run records: those its arithmetic goes through."""


def environment() -> dict[str, Any]:
    """What a run's bits depend on besides its options: package versions and the CPU's code paths.

    The same code and seed give the same weights on one machine and install, not across them
    (``docs/experiments/2026-12-18-recipe-reproduction.md``): torch, numpy and numba each choose
    kernels by the CPU's instruction sets. Recorded in ``config.yaml`` so two runs can be compared.
    """
    import platform
    from importlib import metadata

    import torch

    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    try:  # numpy's runtime dispatch table (not public API): numpy._core from 2.0, numpy.core before
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:
        try:
            from numpy.core._multiarray_umath import __cpu_features__ as features
        except ImportError:
            features = {}
    cpu = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        cpu = next((line.split(":", 1)[1].strip() for line in cpuinfo.open() if line.startswith("model name")), cpu)
    return {
        "python": platform.python_version(),
        "packages": versions,
        "cpu": cpu,
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "numpy_cpu_features": sorted(k for k, on in features.items() if on and k.startswith(("AVX", "FMA"))),
    }


def learning_curve(evaluations: Path, out: Path, title: str) -> None:
    """Mean evaluation return and success rate against steps."""
    from mca_gym.figures import pyplot, save_figure

    data = np.load(evaluations)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    steps = data["timesteps"]
    ax.plot(steps, data["results"].mean(axis=1), "o-", color="tab:blue", label="mean return")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("return", color="tab:blue")
    if "successes" in data and len(data["successes"]):
        twin = ax.twinx()
        twin.plot(steps, 100 * data["successes"].mean(axis=1), "s-", color="tab:green", label="success %")
        twin.set_ylabel("success %", color="tab:green")
        twin.set_ylim(0, 105)  # headroom, so a curve at 100% is not drawn on the frame
    ax.set_title(title)
    fig.tight_layout()
    save_figure(fig, out)
