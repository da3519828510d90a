"""A normal install: the wheel, in a fresh venv, runs the benchmark of the expert and both shipped models anywhere."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*cmd, cwd=None, timeout=900):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    done = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{cmd}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


OUTSIDE = {"mca_gym/baselines/": "baselines/", "mca_gym/train/": "train/", "mca_gym/benchmarks/": "benchmarks/"}
"""The installed packages whose modules live outside ``mca_gym/`` in the checkout (pyproject's package-dir)."""
NOT_SOURCE = shutil.ignore_patterns(
    ".git",
    ".venv*",
    "build",
    "dist",
    "runs",
    "out",
    "*.egg-info",
    "__pycache__",
    "*_cache",
    ".hypothesis",
    "hypothesis_examples",
)
"""What the copy of the checkout leaves out: what is not source, or what tests running beside it may write."""


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """The wheel, built from a copy of the checkout: setuptools keeps its staging folder build/ in the
    source tree and packs whatever is left there, modules deleted since the last build included."""
    source = tmp_path_factory.mktemp("source") / "mca-gym"
    shutil.copytree(ROOT, source, ignore=NOT_SOURCE)
    out = tmp_path_factory.mktemp("dist")
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", out, source)
    (path,) = out.glob("mca_gym-*.whl")
    return path


def test_every_module_of_the_wheel_is_one_of_the_checkout(wheel):
    modules = [n for n in zipfile.ZipFile(wheel).namelist() if n.endswith(".py")]
    assert len(modules) > 50
    for name in modules:
        prefix = next((p for p in OUTSIDE if name.startswith(p)), "")
        source = OUTSIDE[prefix] + name[len(prefix) :] if prefix else name
        assert (ROOT / source).is_file(), f"{name} has no source in the checkout ({source})"


def test_the_wheel_holds_the_models_the_licence_and_no_generic_top_level_name(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"mca_gym"}
    for data in ("baselines/models/ppo_flat.zip", "baselines/models/ppo_supervisor.zip", "train/hyperparams/ppo.yml"):
        assert f"mca_gym/{data}" in names
    assert any(n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE") for n in names)


def test_the_benchmark_runs_from_a_fresh_venv_in_a_folder_with_its_own_train_py(wheel, tmp_path):
    venv = tmp_path / "venv"
    run(sys.executable, "-m", "venv", venv)
    python = venv / "bin" / "python"
    run(python, "-m", "pip", "install", "-q", "torch==2.13.0", f"{wheel}[train]")
    work = tmp_path / "work"
    work.mkdir()
    (work / "train.py").write_text('raise SystemExit("a user\'s own train.py was imported")\n')
    (work / "baselines.py").write_text('raise SystemExit("a user\'s own baselines.py was imported")\n')
    out = run(
        venv / "bin" / "mca-evaluate", "--policy", "expert", "ppo", "ppo-supervisor", "--episodes", "2",
        "--no-named", "--no-progress", cwd=work,
    )  # fmt: skip
    rows = [line for line in out.splitlines() if line.startswith(("| expert ", "| ppo ", "| ppo-supervisor "))]
    assert len(rows) == 3
    assert "usage" in run(python, "-m", "mca_gym.train.evaluate", "--help", cwd=work)


CORE_SCRIPT = """
import importlib.metadata
import importlib.util
import sys

import gymnasium as gym
import numpy as np

import mca_gym
from mca_gym.policies import ExpertPolicy

assert all(importlib.util.find_spec(m) is None for m in ("torch", "stable_baselines3", "tyro"))
envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=4)
obs, _ = envs.reset(seed=0)
first, _ = gym.make("MCA-LimitCycle-v0").reset(seed=3)
assert np.allclose(obs[3], first, atol=1e-5)
expert, state, start = ExpertPolicy.for_env(envs), None, np.ones(4, dtype=bool)
ended = 0
for _ in range(300):
    actions, state = expert.predict(obs, state, start)
    obs, reward, terminated, truncated, info = envs.step(actions)
    start = terminated | truncated
    ended += int(start.sum())
assert ended >= 4 and np.isfinite(reward).all()
print(ended, *(importlib.metadata.version(name) for name in sys.argv[1:]))
"""


def oldest_core_dependencies() -> dict[str, str]:
    """Each core dependency of pyproject.toml and its lower bound (``name>=X.Y``), which each must have."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    bounds = {}
    for requirement in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]:
        name, sep, low = requirement.partition(">=")
        assert sep and low.replace(".", "").isdigit(), f"core dependency without a plain lower bound: {requirement}"
        bounds[name] = low
    return bounds


def test_the_core_install_runs_envs_and_the_expert_on_the_oldest_releases_it_admits(wheel, tmp_path):
    """The wheel without extras (no torch, SB3 or tyro), each core dependency at its lower bound's release
    (``numpy>=1.24`` installs numpy 1.24.*)."""
    bounds = oldest_core_dependencies()
    venv = tmp_path / "venv"
    run(sys.executable, "-m", "venv", venv)
    python = venv / "bin" / "python"
    run(python, "-m", "pip", "install", "-q", *(f"{name}=={low}.*" for name, low in bounds.items()), wheel)
    ended, *versions = run(python, "-c", CORE_SCRIPT, *bounds, cwd=tmp_path).split()
    assert int(ended) >= 4
    for (name, low), version in zip(bounds.items(), versions, strict=True):
        assert version.startswith(low + "."), (name, version)
