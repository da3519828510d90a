"""``train.sweep``: planning refuses bad input up front; trials are idempotent and resumable; the summary."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("tyro")  # the train extra

from mca_gym.train import sweep  # noqa: E402
from mca_gym.train.sweep import SweepArgs  # noqa: E402

TINY = {
    "total_timesteps": 512,
    "eval_episodes": 3,
    "grid": '{"n_steps": [128]}',  # two rollouts of 2 x 128 steps
    "train_args": '{"eval_freq": 100000, "eval_episodes": 1, "checkpoint_freq": 256}',
}


def args(tmp_path: Path, **overrides) -> SweepArgs:
    return SweepArgs(**{"out": tmp_path / "sweep", "seeds": (0, 1), **TINY, **overrides})


def test_plan_is_the_product_of_grid_and_seeds(tmp_path):
    trials = sweep.plan(args(tmp_path, grid='{"n_epochs": [1, 2], "warm_start.steps": [0, 64]}', train_args="{}"))
    assert len(trials) == 8 and len({t.name for t in trials}) == 8
    assert {(t.seed, t.overrides["n_epochs"], t.overrides["warm_start.steps"]) for t in trials} == {
        (s, e, b) for s in (0, 1) for e in (1, 2) for b in (0, 64)
    }


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"grid": '{"no_such_key": [1]}'}, "neither a train.ppo option nor a hyperparameter"),
        ({"grid": '{"n_epochs": []}'}, "non-empty list"),
        ({"grid": '{"seed": [1, 2]}'}, "set by the sweep itself"),
        ({"grid": "[1, 2]"}, "JSON object"),
        ({"train_args": '{"bc_steps": 5}'}, "unknown train.ppo options"),
        ({"train_args": '{"warm_start.dagger_rounds": 2}'}, "needs warm_start.steps"),
        ({"grid": '{"warm_start.lag": [0.5]}', "train_args": '{"warm_start.steps": 10}'}, "supervisor task only"),
        ({"grid": '{"recipe": ["ppo"]}'}, "set by the sweep itself"),
        ({"seeds": (0, 0)}, "distinct"),
        ({"seeds": ()}, "distinct"),
        ({"seeds": (0, 2**31)}, r"in \[0, 2147483648\)"),
        ({"cpus_per_trial": 0.0}, "cpus-per-trial"),
        ({"recipe": "MCA-Nothing-v0"}, "no entry"),
        ({"recipe": "ppo", "grid": '{"warm_start.noise": [2.0]}'}, "WarmStart.noise"),
        ({"eval_env_kwargs": '{"config": {"nope": 1}}'}, "--eval-env-kwargs .* unknown config key"),
        ({"grid": '{"n_envs": [2, 0]}'}, "--n-envs must be >= 1"),
    ],
)
def test_bad_sweeps_are_refused_before_anything_runs(tmp_path, overrides, match):
    with pytest.raises((ValueError, SystemExit), match=match):
        sweep.plan(args(tmp_path, **overrides))
    assert not (tmp_path / "sweep").exists()


def test_sequential_sweep_writes_the_summary_and_reruns_nothing(tmp_path):
    a = args(tmp_path, backend="sequential")
    summary = sweep.main(a)
    assert [row["seed"] for row in summary["trials"]] == [0, 1]
    (aggregate,) = summary["aggregates"].values()
    assert aggregate["seeds"] == [0, 1]
    assert aggregate["success"]["runs"] == [row["success"] for row in summary["trials"]]
    assert 0.0 <= aggregate["success"]["ci_low"] <= aggregate["success"]["iqm"] <= aggregate["success"]["ci_high"]
    for name in ("summary.json", "summary.md", "profile.png"):
        assert (a.out / name).is_file()
    stamps = {p: p.stat().st_mtime_ns for p in a.out.glob("trials/*/result.json")}
    assert len(stamps) == 2
    again = sweep.main(a)
    assert {p: p.stat().st_mtime_ns for p in a.out.glob("trials/*/result.json")} == stamps  # nothing redone
    assert json.dumps(again["aggregates"]) == json.dumps(summary["aggregates"])


def test_a_trial_killed_after_a_checkpoint_continues_from_it(tmp_path):
    a = args(tmp_path, seeds=(3,), backend="sequential")
    (trial,) = sweep.plan(a)
    config = {"trial": {"name": trial.name, "seed": 3, "overrides": trial.overrides}, "sweep": sweep._config(a)}
    first = sweep.run_trial(config)
    folder = a.out / "trials" / trial.name
    (folder / "result.json").unlink()  # as if killed after training, before the result was written
    (Path(first["run"]) / "model.zip").unlink()
    second = sweep.run_trial(config)
    assert second["run"] == first["run"]  # the same run folder, continued
    timing = json.loads((Path(second["run"]) / "timing.json").read_text())
    assert timing["resumed_at"] == 256 and second["success"] == first["success"]


def test_tune_backend_runs_the_trials_as_tune_trials(tmp_path):
    pytest.importorskip("ray.tune", reason="the sweep extra (ray[tune]) is not installed")
    a = args(tmp_path, seeds=(0, 1))
    summary = sweep.main(a)
    assert len(summary["trials"]) == 2 and (a.out / "tune").is_dir()
    sequential = sweep.main(args(tmp_path / "seq", seeds=(0, 1), backend="sequential"))
    assert [r["success"] for r in summary["trials"]] == [r["success"] for r in sequential["trials"]]


def test_trials_start_from_the_recipe_with_the_grid_on_top(tmp_path):
    a = args(tmp_path, recipe="ppo-supervisor", grid='{"warm_start.lag": [0.0, 0.25]}', train_args="{}")
    trials = sweep.plan(a)
    options = [sweep._train_args(a, {}, t.overrides, t.seed, a.hyperparams, a.out) for t in trials]
    assert {o.env_id for o in options} == {"MCA-LimitCycle-Supervisor-v0"}
    assert sorted({o.warm_start.lag for o in options}) == [0.0, 0.25]
    assert all(o.warm_start.steps == 400_000 and o.warm_start.switch_weight == 10.0 for o in options)
    assert all(o.seed == t.seed and o.recipe is None for o, t in zip(options, trials, strict=True))


def test_a_trial_takes_its_cpus_as_torch_threads_and_the_critic_thread_where_it_has_two(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep.os, "cpu_count", lambda: 2)

    def threads(fixed=None, **kw):
        a = args(tmp_path, **kw)
        trial = sweep._train_args(a, fixed or {}, {}, 0, a.hyperparams, a.out)
        return trial.torch_threads, trial.critic_thread

    assert threads(backend="sequential") == (2, True) and threads(cpus_per_trial=2.0) == (2, True)
    assert threads(cpus_per_trial=1.0) == (1, False)  # two trials at once on two cores: one thread each
    assert threads({"critic_thread": True}, cpus_per_trial=1.0) == (1, True)  # --train-args decides
