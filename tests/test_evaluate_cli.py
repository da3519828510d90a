import json
import subprocess
import sys

import pytest

pytest.importorskip("tyro")
pytest.importorskip("matplotlib")

from baselines import expert as expert_cli  # noqa: E402
from train import evaluate  # noqa: E402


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


def test_help_is_typed():
    out = subprocess.run([sys.executable, "-m", "train.evaluate", "--help"], capture_output=True, text=True, check=True)
    assert "--episodes" in out.stdout and "--policy" in out.stdout and "--save-trajectories" in out.stdout


def test_report_figures_by_one_command(tmp_path):
    path = expert_cli.main(expert_cli.Args(scenario="report-two-obstacles", figures=tmp_path))
    assert path.exists() and path.stat().st_size > 10_000
