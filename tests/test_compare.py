"""``logpush compare --quick`` end to end with the smallest settings."""
import csv
import json

import pytest
from PIL import Image

from agents.compare import RESULT_KEYS, SUMMARY_KEYS, compare
from logpush_env.cli import main


def read_csv(path):
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)


def test_quick_compare_writes_every_file_with_the_right_columns(tmp_path, capsys):
    """The planner first, then the RL agents and behaviour cloning appended to the same folder."""
    args = ["compare", "--preset", "box", "--quick", "--tasks", "1", "--timesteps", "256", "--sweep", "1e-3",
            "--max-steps", "25", "--horizon", "25", "--no-progress", "--out", str(tmp_path)]
    main(args + ["--methods", "planner"])
    first = json.loads(capsys.readouterr().out)
    assert [row["method"] for row in first["summary"]] == ["planner open-loop", "planner MPC"]
    main(args + ["--methods", "rl", "--append"])
    capsys.readouterr()
    main(args + ["--methods", "imitation", "--append"])
    summary = json.loads(capsys.readouterr().out)
    methods = ["planner open-loop", "planner MPC", "ppo", "ppo+curriculum", "sac", "sac+curriculum", "bc"]
    assert [row["method"] for row in summary["summary"]] == methods
    assert summary["summary"][:2] == first["summary"]
    columns, rows = read_csv(tmp_path / "results.csv")
    assert tuple(columns) == RESULT_KEYS
    assert len(rows) == len(methods) * 2  # one task at the standard rho and at the swept one
    assert {float(r["exec_rho"]) for r in rows} == {1e-4, 1e-3}
    columns, rows = read_csv(tmp_path / "summary.csv")
    assert tuple(columns) == SUMMARY_KEYS and [r["method"] for r in rows] == methods
    assert all(0.0 <= float(r["success_rate"]) <= 1.0 for r in rows)
    assert all(r["note"].startswith("quick") for r in rows if not r["method"].startswith("planner"))
    columns, rows = read_csv(tmp_path / "rho_sweep.csv")
    assert tuple(columns) == ("method", "exec_rho", "success_rate") and len(rows) == len(methods) * 2
    table = (tmp_path / "summary.md").read_text()
    assert "| method | success_rate |" in table and table.count("\n| ") >= len(methods)
    for name in ("success_vs_compute", "final_errors", "rho_sweep", "side_by_side"):
        with Image.open(tmp_path / f"{name}.png") as image:
            assert image.format == "PNG"
    with Image.open(tmp_path / "side_by_side.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames > 1


@pytest.mark.parametrize("kwargs, match", [({"preset": "hex"}, "unknown preset"), ({"tasks": -1}, "tasks"),
                                           ({"sweep": (0.0,)}, "sweep"), ({"methods": ("dqn",)}, "unknown method")])
def test_bad_compare_arguments_are_refused(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        compare(**{"preset": "box", "quick": True, "out": tmp_path, **kwargs})


def test_shooting_planners_plan_at_the_standard_rho():
    """The iLQR and MPPI rows plan on the model at the standard rho whatever the env's."""
    import gymnasium as gym

    from agents.compare import planner_methods
    from planners import ILQRController, MPPIController

    env = gym.make("logpush_env/PushBox-v0", rho=1e-6)
    ilqr, mppi = (m.make(env) for m in planner_methods(1e-4, 30, ("iLQR MPC", "MPPI")))
    assert isinstance(ilqr, ILQRController) and ilqr.options.final_rho == 1e-4 and ilqr.options.horizon == 30
    assert isinstance(mppi, MPPIController) and mppi.options.model_rho == 1e-4 and mppi.options.horizon == 30
