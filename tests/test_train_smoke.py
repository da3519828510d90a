"""PPO end to end on both tasks: train a few thousand steps, save, reload, evaluate 3 episodes."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.ppo import load_ppo  # noqa: E402
from mca_gym.evaluation import run_episode  # noqa: E402
from train import ppo  # noqa: E402


def _train(tmp_path, env_id, **overrides):
    args = ppo.Args(
        env_id=env_id,
        total_timesteps=2048,
        n_envs=2,
        eval_freq=1024,
        eval_episodes=2,
        checkpoint_freq=1024,
        runs_dir=tmp_path,
        progress=False,
        **overrides,
    )
    return ppo.main(args)


@pytest.mark.parametrize("env_id", ["MCA-LimitCycle-v0", "MCA-LimitCycle-Supervisor-v0"])
def test_train_save_reload_evaluate(tmp_path, env_id):
    run = _train(tmp_path, env_id, subproc=env_id == "MCA-LimitCycle-v0")
    for name in (
        "model.zip",
        "model_vecnormalize.pkl",
        "config.yaml",
        "evaluations.npz",
        "learning_curve.png",
        "timing.json",
    ):
        assert (run / name).stat().st_size > 0, name
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "model_1024.zip",
        "model_1024_vecnormalize.pkl",
        "model_2048.zip",
        "model_2048_vecnormalize.pkl",
    ]
    assert any((run / "tb").rglob("events.out.tfevents.*"))
    policy = load_ppo(run / "model.zip")
    env = gym.make(env_id)
    for seed in range(3):
        record = run_episode(env, policy, seed=seed)
        assert record.metrics.steps > 0 and np.isfinite(record.metrics.path_length)


def test_resume_from_a_checkpoint(tmp_path):
    first = _train(tmp_path / "a", "MCA-LimitCycle-Supervisor-v0", subproc=False)
    resumed = _train(
        tmp_path / "b", "MCA-LimitCycle-Supervisor-v0", subproc=False, resume=first / "checkpoints" / "model_1024.zip"
    )
    assert (resumed / "model.zip").exists()
    assert load_ppo(resumed / "model.zip").model.num_timesteps == 1024 + 2048


def test_behaviour_cloning_warm_start_fits_the_expert(tmp_path):
    run = _train(tmp_path, "MCA-LimitCycle-Supervisor-v0", subproc=False, bc_steps=400, bc_epochs=10)
    text = (run / "config.yaml").read_text()
    assert "bc_final_loss" in text and "bc_transitions: 400.0" in text


def test_missing_model_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="train one with"):
        load_ppo(tmp_path / "nope.zip")


def test_unknown_env_id_in_hyperparameters():
    with pytest.raises(SystemExit, match="no entry"):
        ppo.load_hyperparams(ppo.HYPERPARAMS, "CartPole-v1")
