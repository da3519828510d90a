import json
import subprocess
import sys

import pytest

pytest.importorskip("tyro")
pytest.importorskip("matplotlib")

from mca_gym.baselines import expert as expert_cli  # noqa: E402
from mca_gym.train import evaluate  # noqa: E402


def test_evaluate_writes_tables_records_and_figures(tmp_path):
    args = evaluate.Args(
        policy=("expert", "random"),
        episodes=3,
        out=tmp_path / "out",
        episodes_json=tmp_path / "episodes.json",
        save_trajectories=True,
        progress=False,
    )
    evaluate.main(args)
    out = tmp_path / "out"
    for name in (
        "summary.md",
        "summary.json",
        "summary.csv",
        "episodes.csv",
        "path_ratio.png",
        "switches.png",
        "episode_0.png",
    ):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["suite"]) == {"expert", "random"}
    assert summary["suite"]["expert"]["success_pct"] == 100.0
    assert {r["scenario"] for r in summary["named"]} == {
        "report-one-obstacle",
        "report-two-obstacles",
        "glc-five-obstacles",
    }
    records = json.loads((tmp_path / "episodes.json").read_text())
    assert len(records) == 6 and {r["policy"] for r in records} == {"expert", "random"}
    keys = {
        "success",
        "collision",
        "timeout",
        "path_length",
        "optimal_length",
        "path_ratio",
        "switches",
        "steering_reversals",
        "min_clearance",
        "time_to_goal",
        "trajectory",
        "scenario_index",
    }
    assert keys <= set(records[0])
    assert len(records[0]["trajectory"]) >= 2


def test_same_scenarios_for_every_policy():
    result = evaluate.evaluate(evaluate.Args(policy=("expert", "random"), episodes=2, named=False, progress=False))
    for i in range(2):
        assert result["records"]["expert"][i].scenario == result["records"]["random"][i].scenario


def test_switch_columns_are_undefined_for_a_policy_without_controllers():
    result = evaluate.evaluate(evaluate.Args(policy=("expert", "random"), episodes=2, progress=False))
    assert result["without_modes"] == ["random"]
    table = evaluate.markdown_table(result["suite"], result["without_modes"]).splitlines()
    header = [c.strip() for c in table[0].strip("|").split("|")]
    cells = {row.split("|")[1].strip(): [c.strip() for c in row.strip("|").split("|")] for row in table[2:]}
    for column in ("switches", "sw/obstacle"):
        k = header.index(column)
        assert cells["random"][k] == "-"
        assert float(cells["expert"][k]) > 0
    named = evaluate.named_table(result["named"], result["without_modes"]).splitlines()[2:]
    k = 6  # the switches column of the named table
    for row in named:
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert (cells[k] == "-") == (cells[1] == "random")


def test_scenarios_file_runs_in_order(tmp_path):
    f = tmp_path / "maps.json"
    f.write_text(json.dumps(["report-one-obstacle", {"obstacles": [[5, 5, 0.5]], "start": [1, 5, 0], "goal": [9, 5]}]))
    result = evaluate.evaluate(evaluate.Args(policy=("expert",), scenarios=f, named=False, progress=False))
    recs = result["records"]["expert"]
    assert [r.scenario.name for r in recs] == ["report-one-obstacle", ""]
    assert all(r.metrics.success for r in recs)


def test_unknown_policy_is_a_clear_error():
    with pytest.raises(SystemExit, match="unknown policy"):
        evaluate.evaluate(evaluate.Args(policy=("nope",), episodes=1, progress=False))


def test_env_kwargs_reach_the_env():
    dense = evaluate.evaluate(
        evaluate.Args(policy=("expert",), episodes=2, named=False, progress=False, env_kwargs='{"density": "dense"}')
    )
    default = evaluate.evaluate(evaluate.Args(policy=("expert",), episodes=2, named=False, progress=False))
    n_dense = [len(r.scenario.obstacles) for r in dense["records"]["expert"]]
    n_default = [len(r.scenario.obstacles) for r in default["records"]["expert"]]
    assert n_dense != n_default


@pytest.mark.parametrize("text", ["[1]", "{density: dense}", "3"])
def test_env_kwargs_must_be_a_json_object(text):
    with pytest.raises(SystemExit, match="JSON object"):
        evaluate.evaluate(evaluate.Args(policy=("expert",), episodes=1, progress=False, env_kwargs=text))


def test_a_model_path_is_a_policy(tmp_path):
    pytest.importorskip("stable_baselines3")
    from mca_gym.baselines import env_id_for, is_policy

    assert is_policy("ppo:runs/x/model.zip") and is_policy("ppo-supervisor:m.zip")
    assert not is_policy("ppo:") and not is_policy("expert:m.zip")
    assert env_id_for("ppo-supervisor:m.zip", "MCA-LimitCycle-v0") == "MCA-LimitCycle-Supervisor-v0"
    with pytest.raises(FileNotFoundError, match="train one with"):
        evaluate.evaluate(evaluate.Args(policy=(f"ppo:{tmp_path}/missing.zip",), episodes=1, progress=False))


def test_a_missing_model_is_refused_before_any_episode_runs(tmp_path, monkeypatch):
    """The second policy's broken file stops the command before the first policy's episodes run."""
    pytest.importorskip("stable_baselines3")
    ran = []
    monkeypatch.setattr(evaluate, "run_episodes", lambda *a, **k: ran.append(a) or [])
    with pytest.raises(FileNotFoundError, match="train one with"):
        evaluate.evaluate(evaluate.Args(policy=("expert", f"ppo:{tmp_path}/missing.zip"), episodes=1, progress=False))
    missing = f"ppo-ensemble:{tmp_path}/a.zip,{tmp_path}/b.zip,{tmp_path}/c.zip"
    with pytest.raises(FileNotFoundError, match="train one with"):
        evaluate.evaluate(evaluate.Args(policy=("expert", missing), episodes=1, progress=False))
    assert ran == []


def test_help_is_typed():
    out = subprocess.run([sys.executable, "-m", "train.evaluate", "--help"], capture_output=True, text=True, check=True)
    for flag in ("--episodes", "--policy", "--save-trajectories", "--env-kwargs"):
        assert flag in out.stdout


@pytest.mark.parametrize("module", ["baselines.expert", "baselines.glc"])
def test_a_refused_scenario_ends_a_figure_command_with_its_message(module):
    out = subprocess.run([sys.executable, "-m", module, "--scenario", "nope"], capture_output=True, text=True)
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert out.stderr.strip().startswith("error: unknown scenario name 'nope'")


def test_report_figures_by_one_command(tmp_path):
    path = expert_cli.main(expert_cli.Args(scenario="report-two-obstacles", figures=tmp_path))
    assert path.exists() and path.stat().st_size > 10_000


def test_torch_threads_must_be_positive():
    with pytest.raises(SystemExit, match="--torch-threads must be >= 1"):
        evaluate.evaluate(evaluate.Args(policy=("expert",), episodes=1, progress=False, torch_threads=0))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [({"env_id": "Nope-v0"}, "doesn't exist"), ({"env_kwargs": '{"config": {"nope": 1}}'}, "unknown config key")],
)
def test_an_unknown_env_id_or_option_is_named_before_anything_is_written(tmp_path, overrides, message):
    args = evaluate.Args(policy=("expert",), episodes=1, progress=False, out=tmp_path / "out", **overrides)
    with pytest.raises(SystemExit, match=message):
        evaluate.evaluate(args)
    assert not (tmp_path / "out").exists()


def test_video_holds_every_frame_of_the_first_episodes(tmp_path):
    pytest.importorskip("moviepy")
    from moviepy import VideoFileClip

    args = evaluate.Args(
        policy=("expert",), episodes=5, named=False, progress=False, video=tmp_path / "v", video_episodes=2
    )
    evaluate.main(args)
    records = evaluate.evaluate(evaluate.Args(policy=("expert",), episodes=2, named=False, progress=False))
    steps = sum(r.metrics.steps + 1 for r in records["records"]["expert"])  # a reset frame, then one per step
    clip = VideoFileClip(str(tmp_path / "v" / "expert.mp4"))
    try:
        assert clip.size == [512, 512] and clip.fps == 10
        assert round(clip.duration * clip.fps) == steps
    finally:
        clip.close()
    assert sorted(p.name for p in (tmp_path / "v").iterdir()) == ["expert.mp4"]  # no partial file left


def test_video_writer_refuses_nothing_to_write(tmp_path):
    pytest.importorskip("moviepy")
    from mca_gym.video import write_mp4

    with pytest.raises(ValueError, match="no frames"):
        write_mp4([], tmp_path / "x.mp4", 10)
    assert not any(tmp_path.iterdir())
