"""``logpush report``: the README's headline table is made from the stored comparison files."""
from pathlib import Path

import pytest

from agents.compare.report import BEGIN, END, SOURCES, headline_table, replace_block, report, sweep_table

ROOT = Path(__file__).resolve().parents[1]
HEADER = "method,success_rate,success_ci,runs,max_reward_mean,planning_s_per_task,training_s\n"


def test_committed_headline_tables_match_the_stored_files():
    assert report(ROOT / "README.md", ROOT / "docs" / "compare", check=True,
                  imitation=ROOT / "docs" / "imitation.md", models=ROOT / "models",
                  calibration=ROOT / "docs" / "calibration.md")["up_to_date"]


def test_sweep_table_is_made_from_each_sweeps_files():
    """A row of models/README.md's table: its seeds' success from summary.json, its training
    wall time from each run.json."""
    import json

    row = next(line for line in sweep_table(ROOT / "models").splitlines() if line.startswith("| box_sac_none |"))
    summary = json.loads((ROOT / "models" / "box_sac_none" / "summary.json").read_text())
    assert ", ".join(f"{r['success_rate']:.2f}" for r in summary["per_seed"]) in row
    walls = [json.loads((ROOT / "models" / "box_sac_none" / f"seed_{k}" / "run.json").read_text())["wall_time_s"]
             for k in summary["seeds"]]
    assert f"{sum(walls) / len(walls):,.0f} ({min(walls):,.0f}-{max(walls):,.0f})" in row and "SAC, batch 256" in row


def test_table_joins_the_comparisons_and_names_ipopt(tmp_path):
    (tmp_path / SOURCES[0][1]).mkdir()
    (tmp_path / SOURCES[0][1] / "summary.csv").write_text(
        HEADER + 'planner MPC,0.99,"0.99 [0.97, 1.00]",,,12.2,\nshac,1.0,"1.00 [0.82, 1.00]",5,,,583\n')
    (tmp_path / SOURCES[1][1]).mkdir()
    (tmp_path / SOURCES[1][1] / "summary.csv").write_text(HEADER + 'shac,0.05,"0.05 [0.00, 0.18]",5,0.932,,583\n')
    (tmp_path / SOURCES[2][1]).mkdir()
    (tmp_path / SOURCES[2][1] / "summary.csv").write_text(HEADER + 'shac,0.4,"0.41 [0.01, 0.85]",5,0.886,,583\n')
    lines = headline_table(tmp_path).splitlines()
    assert len(lines) == 4  # header, rule, two methods
    assert SOURCES[3][0] not in lines[0]  # a comparison not stored has no column
    ipopt, shac = lines[2], lines[3]
    assert ipopt.startswith("| IPOPT MPC | 0.99 [0.97, 1.00] | - | - |") and "12.2 s per task" in ipopt
    assert ("| 1.00 [0.82, 1.00], 5 seeds | 0.05 [0.00, 0.18], 5 seeds, max reward 0.932 | 0.41 [0.01, 0.85], 5 seeds, "
            "max reward 0.886 |") in shac
    assert shac.endswith("| 583 s |")


def test_check_fails_on_a_stale_table(tmp_path, cli_error):
    readme = tmp_path / "README.md"
    readme.write_text(f"front\n{BEGIN}\n| stale |\n{END}\nback\n")
    error = cli_error(["report", "--readme", str(readme), "--docs", str(ROOT / "docs" / "compare"), "--check"])
    assert "differs" in error
    report(readme, ROOT / "docs" / "compare")
    text = readme.read_text()
    assert text.startswith("front\n") and text.endswith("back\n") and "| stale |" not in text
    assert report(readme, ROOT / "docs" / "compare", check=True)["up_to_date"]
    with pytest.raises(ValueError, match="no generated block"):
        replace_block("no markers", "table")
