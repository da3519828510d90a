"""Fault injection: training killed with SIGKILL at random moments (some during a file write), then resumed."""

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
yaml = pytest.importorskip("yaml")

from mca_gym.baselines.ppo import read_manifest  # noqa: E402
from mca_gym.train import ppo  # noqa: E402

ENV_ID = "MCA-LimitCycle-v0"
TOTAL, ROLLOUT, EVERY = 3072, 128, 256
"""Steps of the run, steps per update (2 envs x 64), and the checkpoint and evaluation interval."""
ROOT = Path(__file__).resolve().parents[1]


def launch(*args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "train.ppo", *args], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )


def temporaries(run):
    return [p for folder in (run, run / "checkpoints") if folder.is_dir() for p in folder.glob(".*.tmp")]


def kill_when(process, ready, timeout=120.0):
    """SIGKILL ``process`` as soon as ``ready()`` holds; False if it finished first."""
    deadline = time.monotonic() + timeout
    while process.poll() is None and time.monotonic() < deadline:
        if ready():
            process.send_signal(signal.SIGKILL)
            process.wait()
            return True
        time.sleep(0.0005)
    process.wait()
    return False


def check_readable(run):
    """Every file the run has is whole: no kill may leave a truncated or unreadable one."""
    yaml.safe_load((run / "config.yaml").read_text())
    for name in ("milestones.json", "timing.json"):
        if (run / name).exists():
            json.loads((run / name).read_text())
    if (run / "evaluations.npz").exists():
        with np.load(run / "evaluations.npz") as data:
            steps = data["timesteps"].tolist()
        assert steps == sorted(set(steps)) and all(s % EVERY == 0 for s in steps)
    for model in [run / "model.zip", *(run / "checkpoints").glob("*.zip")]:
        if model.exists():
            manifest, statistics = read_manifest(model)
            assert manifest["normalized"] == (statistics is not None)
            assert zipfile.ZipFile(model).testzip() is None


def latest_checkpoint(run):
    steps = [int(p.stem.split("_")[1]) for p in (run / "checkpoints").glob("model_*.zip")]
    return max(steps, default=0)


def test_training_survives_sigkill_at_random_moments(tmp_path):
    rng = np.random.default_rng(0)
    hyperparams = tmp_path / "ppo.yml"
    entry = {**ppo.load_hyperparams(ppo.HYPERPARAMS, ENV_ID), "n_steps": ROLLOUT // 2}
    hyperparams.write_text(yaml.safe_dump({ENV_ID: entry}))
    first = launch(
        "--env-id", ENV_ID, "--hyperparams", str(hyperparams), "--runs-dir", str(tmp_path / "runs"),
        "--total-timesteps", str(TOTAL), "--n-envs", "2", "--eval-freq", str(EVERY), "--eval-episodes", "1",
        "--checkpoint-freq", str(EVERY), "--no-progress",
    )  # fmt: skip
    runs = tmp_path / "runs"
    assert kill_when(first, lambda: runs.is_dir() and any(runs.glob("*/checkpoints/model_*.zip")))
    (run,) = runs.iterdir()
    kills, during_write = 0, 0
    for attempt in range(6):
        check_readable(run)
        before = latest_checkpoint(run)
        process = launch("--resume", str(run), "--no-progress")
        if attempt % 2:  # kill while a file is being written (a temporary exists)
            killed = kill_when(process, lambda: bool(temporaries(run)))
            during_write += killed
        else:  # kill at a random moment after the resumed run has started
            delay = float(rng.uniform(0.5, 4.0))
            start = time.monotonic()
            killed = kill_when(process, lambda start=start, delay=delay: time.monotonic() - start > delay)
        kills += killed
        if not killed:
            break
        assert latest_checkpoint(run) >= before  # a resumed run never goes back before its checkpoint
    final = launch("--resume", str(run), "--no-progress")
    out, err = final.communicate(timeout=300)
    assert final.returncode == 0, err.decode()[-2000:]
    check_readable(run)
    assert kills >= 3 and during_write >= 1
    manifest, _ = read_manifest(run / "model.zip")
    assert manifest["num_timesteps"] == TOTAL  # the requested total, not more
    with np.load(run / "evaluations.npz") as data:  # one history, every evaluation exactly once
        assert data["timesteps"].tolist() == list(range(EVERY, TOTAL + 1, EVERY))
    assert not temporaries(run)  # the killed writes' temporaries were cleaned
    assert [p.name for p in runs.iterdir()] == [run.name]  # no second run folder
