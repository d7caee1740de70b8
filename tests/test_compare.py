"""``logpush compare --quick`` end to end with the smallest settings."""
import csv
import importlib.util
import json
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from agents.compare.compare import RESULT_KEYS, SUMMARY_KEYS, compare
from logpush_env.cli import main


def read_csv(path):
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)


def test_quick_compare_writes_every_file_with_the_right_columns(tmp_path, capsys, cli_error):
    """The planner first, then the RL agents and behaviour cloning appended to the same folder."""
    args = ["compare", "--preset", "box", "--quick", "--tasks", "1", "--timesteps", "256", "--sweep", "1e-3",
            "--max-steps", "25", "--horizon", "25", "--no-progress", "--out", str(tmp_path)]
    assert "no earlier run to keep" in cli_error(args + ["--methods", "rl", "--append"])
    main(args + ["--methods", "planner"])
    first = json.loads(capsys.readouterr().out)
    assert [row["method"] for row in first["summary"]] == ["planner open-loop", "planner MPC"]
    planner_rows = read_csv(tmp_path / "results.csv")[1]
    main(args + ["--methods", "ppo", "sac+curriculum", "--append"])  # one of each kind: two tiny trainings
    capsys.readouterr()
    main(args + ["--methods", "imitation", "--append"])
    summary = json.loads(capsys.readouterr().out)
    methods = ["planner open-loop", "planner MPC", "ppo", "sac+curriculum", "bc"]
    assert [row["method"] for row in summary["summary"]] == methods
    assert summary["summary"][:2] == first["summary"]
    columns, rows = read_csv(tmp_path / "results.csv")
    assert tuple(columns) == RESULT_KEYS
    assert len(rows) == len(methods) * 2  # one task at the standard rho and at the swept one
    assert rows[:len(planner_rows)] == planner_rows  # kept through two appends, cell for cell
    failed = {r["method"] for r in rows if r["success"] == "False" and float(r["exec_rho"]) == 1e-4}
    with np.load(tmp_path / "trajectories.npz") as stored:  # failures.png's episodes, kept through the appends
        kept = {key.split(" ", 3)[3]: stored[key].shape for key in stored.files if key.startswith("failed ")}
    assert set(kept) == failed and {"ppo", "sac+curriculum"} <= failed  # 25 steps of a 256-step training fail
    assert all(shape[1] == 4 and shape[0] > 1 for shape in kept.values())  # states (T+1, nq) of the box
    curves = json.loads((tmp_path / "run.json").read_text())["curves"]  # the RL runs', kept by the last append
    assert {"ppo", "sac+curriculum"} <= set(curves)
    assert all(len(wall) == len(success) > 0 and all(0 <= v <= 1 for v in success) for wall, success in curves.values())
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
    failed = [r for r in read_csv(tmp_path / "results.csv")[1] if r["success"] == "False" and float(r["exec_rho"]) == 1e-4]
    if failed:  # the last run's failures, drawn (a 25-step episode of a tiny learner fails)
        assert "failure_coverage" in summary["files"] and "failures" in summary["files"]
        with Image.open(tmp_path / "failures.png") as image:
            assert image.format == "PNG"


@pytest.mark.parametrize("kwargs, match", [({"preset": "hex"}, "unknown preset"), ({"tasks": -1}, "tasks"),
                                           ({"sweep": (0.0,)}, "sweep"), ({"methods": ("dqn",)}, "unknown method")])
def test_bad_compare_arguments_are_refused(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        compare(**{"preset": "box", "quick": True, "out": tmp_path, **kwargs})


def test_shooting_planners_plan_at_the_standard_rho():
    """The iLQR and MPPI rows plan on the model at the standard rho whatever the env's."""
    import gymnasium as gym

    from agents.compare.compare import planner_methods
    from planners import ILQRController, MPPIController

    env = gym.make("logpush_env/PushBox-v0", rho=1e-6)
    ilqr, mppi = (m.make(env) for m in planner_methods(1e-4, 30, ("iLQR MPC", "MPPI")))
    assert isinstance(ilqr, ILQRController) and ilqr.options.final_rho == 1e-4 and ilqr.options.horizon == 30
    assert isinstance(mppi, MPPIController) and mppi.options.model_rho == 1e-4 and mppi.options.horizon == 30


def test_sweeps_pool_over_seeds_and_planners_get_an_interval_over_tasks():
    """Hand-made results: five PPO seeds (IQM over seeds), three curriculum seeds, a planner."""
    from scipy.stats import trim_mean

    from agents.compare.compare import curriculum_improvement, pool_runs

    rho = 1e-4
    ppo = {0: [0, 0, 0, 0], 1: [0, 0, 0, 1], 2: [1, 1, 0, 1], 3: [1, 1, 1, 1], 4: [1, 1, 1, 0]}
    results = [{"method": "ppo", "train_seed": k, "exec_rho": r, "success": bool(s or r != rho)}
               for k, v in ppo.items() for s in v for r in (rho, 1e-3)]  # the other rho: all solved, ignored
    results += [{"method": "ppo+curriculum", "train_seed": k, "exec_rho": rho, "success": True} for k in range(3)]
    results += [{"method": "planner MPC", "train_seed": None, "exec_rho": rho, "success": bool(s)} for s in (1, 0, 1, 1)]
    rows = [{"method": "ppo", "success_rate": float(np.mean(v)), "training_s": 10.0 + k,
             "steps_to_success_mean": 50.0 + k if any(v) else None, "planning_s_per_task": None} for k, v in ppo.items()]
    rows.append({"method": "planner MPC", "success_rate": 0.75, "training_s": None, "steps_to_success_mean": 40.0,
                 "planning_s_per_task": 2.0})
    pooled = {row["method"]: row for row in pool_runs(rows, results, rho)}
    per_seed = [0.0, 0.25, 0.75, 1.0, 0.75]
    assert pooled["ppo"]["success_rate"] == pytest.approx(trim_mean(per_seed, 0.25))  # (0.25 + 0.75 + 0.75) / 3
    assert pooled["ppo"]["runs"] == 5 and pooled["ppo"]["training_s"] == pytest.approx(12.0)
    assert pooled["ppo"]["steps_to_success_mean"] == pytest.approx(np.mean([51, 52, 53, 54]))  # seed 0: no success
    assert pooled["ppo"]["success_ci"].startswith("0.58 [")
    assert pooled["planner MPC"]["success_rate"] == 0.75 and pooled["planner MPC"]["runs"] is None
    assert pooled["planner MPC"]["success_ci"].startswith("0.75 [")
    for row in pooled.values():
        assert row["success_low"] <= row["success_rate"] <= row["success_high"]
        assert row["success_ci"].endswith(f"[{row['success_low']:.2f}, {row['success_high']:.2f}]")
    # every curriculum seed (1.0) beats 4 of the 5 PPO seeds and ties one
    improvement = curriculum_improvement(results, rho)
    assert list(improvement) == ["ppo+curriculum vs ppo"]
    assert improvement["ppo+curriculum vs ppo"]["probability"] == pytest.approx(4.5 / 5)


def test_total_compute_adds_training_to_the_test_episodes_planning_or_inference():
    from agents.compare.plots import total_compute_s

    planner = {"training_s": None, "test_compute_s": 120.0, "planning_s_per_task": 1.2}
    learner = {"training_s": 800.0, "test_compute_s": 3.5, "planning_s_per_task": None}
    assert total_compute_s(planner) == 120.0 and total_compute_s(learner) == 803.5
    older = {"training_s": 800.0, "planning_s_per_task": None, "inference_us_per_step": 500.0,
             "steps_to_success_mean": None}  # a run stored before test_compute_s: 300 steps of inference
    assert total_compute_s(older) == pytest.approx(800.15)


HAVE_RAY = importlib.util.find_spec("ray") is not None
REPO = Path(__file__).resolve().parents[1]
# two tasks, IPOPT MPC, the first of them also at rho 1e-3; the planner suite: IPOPT MPC and open loop
TINY_COMPARE = dict(preset="box", quick=True, tasks=2, sweep=(1e-3,), sweep_tasks=1, max_steps=20, horizon=25,
                    methods=("planner MPC",), progress=False)
TINY_SUITE = ["--presets", "box", "--tasks", "1", "--batch", "0", "--ipopt-variants", "log_domain",
              "--mpc-steps", "30", "--horizon", "25"]
WALL_TIMES = {"compute_s", "planning_s_per_task", "inference_us_per_step", "test_compute_s", "plan_time_s", "solve_s"}


def planner_suite():
    spec = importlib.util.spec_from_file_location("planner_suite", REPO / "benchmarks" / "planner_suite.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def rows_without_wall_times(path):
    columns, rows = read_csv(path)
    return columns, [{k: v for k, v in r.items() if k not in WALL_TIMES} for r in rows]


@pytest.mark.skipif(not HAVE_RAY, reason="Ray is not installed (the scale extra)")
def test_compare_refuses_a_ray_address_that_does_not_answer(tmp_path, cli_error):
    from test_sweep import closed_port

    address = f"127.0.0.1:{closed_port()}"
    start = time.perf_counter()
    assert f"no Ray cluster answers at '{address}'" in cli_error(
        ["compare", "--preset", "box", "--quick", "--tasks", "1", "--methods", "MPPI", "--no-progress",
         "--out", str(tmp_path), "--executor", "ray", "--address", address])
    assert time.perf_counter() - start < 10
    with pytest.raises(ValueError, match="tasks per job must be an integer >= 1, got 0"):
        compare("box", quick=True, out=tmp_path, methods=("MPPI",), tasks_per_job=0)


def test_the_full_budget_ppo_sweep_is_its_own_row_with_each_seeds_training():
    """``ppo 10M`` (the ``rl`` group) loads every seed of models/pusht_ppo_none_10M with its
    training's wall time and env steps; presets without such a sweep have no row."""
    from agents.compare.compare import select_methods, stored_methods
    from agents.evaluation.runs import RUN_FILE, seed_dirs

    assert "ppo 10M" in select_methods(["rl"]) and "ppo 10M" not in select_methods(["first_order"])
    models = REPO / "models"
    runs = {run["seed"]: run for run in (json.loads((p / RUN_FILE).read_text())
                                         for p in seed_dirs(models / "pusht_ppo_none_10M"))}
    methods = stored_methods("pusht", False, models, ("ppo 10M",))
    assert sorted(m.run for m in methods) == sorted(runs) and len(runs) >= 3
    for m in methods:
        assert m.name == "ppo 10M" and (m.training_s, m.training_env_steps) == (runs[m.run]["wall_time_s"],
                                                                               runs[m.run]["env_steps"])
    assert stored_methods("box", False, models, ("ppo 10M",)) == []
    assert stored_methods("pusht", True, models, ("ppo 10M",)) == []  # quick mode trains its own


def test_every_method_has_its_own_colour_and_marker():
    from agents.compare.method_names import METHOD_NAMES
    from agents.compare.style import STYLES, display_name, style

    shown = [display_name(name) for name in METHOD_NAMES]
    assert all(name in STYLES for name in shown)
    looks = [(style(name)["color"], style(name)["marker"]) for name in METHOD_NAMES]
    assert len(set(looks)) == len(looks) and len({c for c, _ in looks}) == len(looks)
