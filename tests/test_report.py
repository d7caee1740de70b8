"""``logpush report``: every generated table of the README, docs/ and models/README.md is made
from the stored files it quotes, and a table that differs from them is caught."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from agents.compare.doc_tables import SOURCES, comparison_table, headline_table, read_csv, sweep_table
from agents.compare.report import BLOCKS, markers, replace_block, report

ROOT = Path(__file__).resolve().parents[1]
HEADER = "method,success_rate,success_ci,runs,max_reward_mean,planning_s_per_task,training_s\n"


def test_committed_pages_match_the_stored_files():
    """Every block of BLOCKS, in every page, is what the stored files make now."""
    assert report(ROOT, check=True)["up_to_date"]


def copy_pages(to: Path) -> None:
    for page in {page for page, _, _ in BLOCKS}:
        (to / page).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / page, to / page)


def test_a_block_edited_by_hand_is_caught_and_rewritten(tmp_path, cli_error):
    copy_pages(tmp_path)
    page = tmp_path / "docs" / "gym_pusht.md"
    original = page.read_text()
    begin, end = markers("levers")
    head, rest = original.split(begin)
    block, tail = rest.split(end)
    assert "| 0.15 |" in block
    page.write_text(head + begin + block.replace("| 0.15 |", "| 0.16 |", 1) + end + tail)
    error = cli_error(["report", "--root", str(ROOT), "--pages", str(tmp_path), "--check"])
    assert str(page) in error and "levers" in error and "differ" in error
    assert report(ROOT, pages=tmp_path)["rewritten"] == {str(page): ["levers"]}
    assert page.read_text() == original
    assert report(ROOT, check=True, pages=tmp_path)["up_to_date"]


def test_a_page_without_its_block_is_refused_before_anything_is_written(tmp_path, cli_error):
    copy_pages(tmp_path)
    readme = tmp_path / "README.md"
    readme.write_text(f"front\n{markers('headline')[0]}\n| stale |\n{markers('headline')[1]}\nback\n")
    (tmp_path / "docs" / "rl.md").write_text("no markers\n")
    error = cli_error(["report", "--root", str(ROOT), "--pages", str(tmp_path)])
    assert "rl.md" in error and "no generated block" in error
    assert "| stale |" in readme.read_text()  # nothing written
    with pytest.raises(ValueError, match="no generated block"):
        replace_block("no markers", "table", *markers("headline"))


def test_report_imports_no_jax():
    code = ("import sys; from agents.compare.report import report; report(sys.argv[1], check=True); "
            "assert 'jax' not in sys.modules and 'torch' not in sys.modules")
    subprocess.run([sys.executable, "-c", code, str(ROOT)], check=True, cwd=ROOT)


def test_comparison_table_is_made_from_the_summary_and_the_rho_sweep():
    """A row of docs/compare.md's push-T table: its interval from summary.csv, its success at
    rho 1e-6 from rho_sweep.csv, its CPU seconds the training plus the test episodes' compute."""
    summary = {row["method"]: row for row in read_csv(ROOT / "docs/compare/pusht/summary.csv")}["shac"]
    sweep = {row["method"]: row for row in read_csv(ROOT / "docs/compare/pusht/rho_sweep.csv")
             if float(row["exec_rho"]) == 1e-6}["shac"]
    lines = comparison_table(ROOT, "pusht").splitlines()
    row = next(line for line in lines if line.startswith("| shac |")).split(" | ")
    header = lines[0].split(" | ")
    assert row[1] == summary["success_ci"]
    assert row[header.index("success at rho 1e-6, first 20 tasks")] == f"{float(sweep['success_rate']):.2f}"
    cpu = float(summary["training_s"]) + float(summary["test_compute_s"])
    assert row[header.index("CPU s in all")] == f"{cpu:,.0f}"


def test_sweep_table_is_made_from_each_sweeps_files():
    """A row of models/README.md's table: its seeds' success from summary.json, its training
    wall time from each run.json."""
    row = next(line for line in sweep_table(ROOT).splitlines() if line.startswith("| box_sac_none |"))
    summary = json.loads((ROOT / "models" / "box_sac_none" / "summary.json").read_text())
    assert ", ".join(f"{r['success_rate']:.2f}" for r in summary["per_seed"]) in row
    walls = [json.loads((ROOT / "models" / "box_sac_none" / f"seed_{k}" / "run.json").read_text())["wall_time_s"]
             for k in summary["seeds"]]
    assert f"{sum(walls) / len(walls):,.0f} ({min(walls):,.0f}-{max(walls):,.0f})" in row and "SAC, batch 256" in row


def test_headline_table_joins_the_comparisons_and_names_ipopt(tmp_path):
    docs = tmp_path / "docs" / "compare"
    stored = ('planner MPC,0.99,"0.99 [0.97, 1.00]",,,12.2,\nshac,1.0,"1.00 [0.82, 1.00]",5,,,583\n',
              'shac,0.05,"0.05 [0.00, 0.18]",5,0.932,,583\n', 'shac,0.4,"0.41 [0.01, 0.85]",5,0.886,,583\n')
    for (_, name), rows in zip(SOURCES, stored):
        (docs / name).mkdir(parents=True)
        (docs / name / "summary.csv").write_text(HEADER + rows)
    lines = headline_table(tmp_path).splitlines()
    assert len(lines) == 4  # header, rule, two methods
    assert SOURCES[3][0] not in lines[0]  # a comparison not stored has no column
    ipopt, shac = lines[2], lines[3]
    assert ipopt.startswith("| IPOPT MPC | 0.99 [0.97, 1.00] | - | - |") and "12.2 s per task" in ipopt
    assert ("| 1.00 [0.82, 1.00], 5 seeds | 0.05 [0.00, 0.18], 5 seeds, max reward 0.932 | 0.41 [0.01, 0.85], 5 seeds, "
            "max reward 0.886 |") in shac
    assert shac.endswith("| 583 s |")


def test_demo_scaling_rows_table_and_figure_come_from_each_models_files(tmp_path):
    """Each demonstration model's run.json and plain gym-pusht evaluation give its row, its
    teacher from its name, rows sorted by teacher and episode count; the figure is written."""
    from agents.imitation.demo_scaling import EVAL_DIR, SOURCES, scaling_figure, scaling_rows, scaling_table, source_of

    mpc, shac = "diffusion_pusht_mpc_", "diffusion_pusht_shac_"
    for name, episodes, success in ((mpc + "b", 1024, 91.2), (mpc + "a", 206, 60.4), (shac + "a", 206, 70.0)):
        (tmp_path / name / EVAL_DIR).mkdir(parents=True)
        (tmp_path / name / "run.json").write_text(json.dumps(
            {"dataset": "mpc/pusht.zarr", "episodes": episodes, "samples": 89 * episodes, "gradient_steps": 9000,
             "wall_time_s": 1800.0}))
        (tmp_path / name / EVAL_DIR / "summary.json").write_text(json.dumps(
            {"episodes": 500, "first_seed": 1000, "pc_success": success, "avg_max_reward": 0.9}))
    rows = scaling_rows([tmp_path / (shac + "a"), tmp_path / (mpc + "b"), tmp_path / (mpc + "a")])
    assert [(r["model"], r["source"], r["pc_success"]) for r in rows] == [
        (mpc + "a", SOURCES[mpc], 60.4), (mpc + "b", SOURCES[mpc], 91.2), (shac + "a", SOURCES[shac], 70.0)]
    table = scaling_table(rows).splitlines()
    assert len(table) == 5 and f"| {mpc}a | {SOURCES[mpc]} | 206 / 18334 |" in table[2] and "| 91.2 |" in table[3]
    assert "500 (1000-1499)" in table[2]
    with pytest.raises(ValueError, match="'dp_c' is not a model of LogPush-made demonstrations"):
        source_of("dp_c")
    assert scaling_figure(rows, tmp_path / "fig" / "scaling.png").stat().st_size > 1000


def test_acting_rows_name_each_evaluations_settings_the_trained_ones_where_none_replaced(tmp_path):
    """The model's own evaluation reads as its trained acting; each ``acting/`` evaluation as the
    settings it replaced (the rest trained), sorted by seeds and then by executed steps, longest first."""
    from agents.imitation.demo_scaling import ACTING_DIR, EVAL_DIR, acting_rows, acting_table

    model = tmp_path / "diffusion_pusht_shac_a"
    evaluations = {EVAL_DIR: ({}, 1000, 88.8), f"{ACTING_DIR}/two": ({"execute": 2}, 1000, 100.0),
                   f"{ACTING_DIR}/four_val": ({"execute": 4, "inference_steps": 5}, 7000, 99.0)}
    for folder, (acting, first, success) in evaluations.items():
        (model / folder).mkdir(parents=True)
        (model / folder / "summary.json").write_text(json.dumps(
            {"first_seed": first, "episodes": 500, "pc_success": success, "avg_max_reward": 0.99,
             **({"acting": acting} if acting else {})}))
    (model / "run.json").write_text(json.dumps({"settings": {"execute": 8, "inference_steps": 10}}))
    rows = acting_rows([model])
    assert [(r["execute"], r["inference_steps"], r["first_seed"], r["pc_success"]) for r in rows] == [
        (8, 10, 1000, 88.8), (2, 10, 1000, 100.0), (4, 5, 7000, 99.0)]
    table = acting_table(rows).splitlines()
    assert len(table) == 5 and table[3] == "| diffusion_pusht_shac_a | 2 | 10 | 500 (1000-1499) | 100.0 | 0.990 |"
