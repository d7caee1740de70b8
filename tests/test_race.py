"""``logpush race``: the learners' curves over seeds and the planners' points, from the stored files."""
import json
from pathlib import Path

import numpy as np
import pytest

from agents.compare.doc_tables import read_summary
from agents.compare.race import HELD_OUT, band, race, race_rows, stored_learners
from agents.evaluation.runs import seed_dirs


def test_band_is_the_seeds_mean_on_a_shared_grid_with_an_interval_around_it():
    curves = [(np.array([10.0, 20.0, 40.0]), np.array([0.0, 0.5, 1.0])),
              (np.array([15.0, 30.0]), np.array([0.2, 0.6]))]
    grid, mean, (low, high) = band(curves)
    assert grid[0] == 10.0 and grid[-1] == 30.0  # the first evaluation of any seed to the shortest seed's end
    second = np.interp(grid, *curves[1], left=0.0)  # 0 before its first evaluation
    np.testing.assert_allclose(mean, (np.interp(grid, *curves[0]) + second) / 2)
    assert np.all(low <= mean + 1e-12) and np.all(mean <= high + 1e-12) and np.any(high > low)


def test_the_race_on_push_t_reads_the_stored_runs_and_comparison(tmp_path):
    out = tmp_path / "race"
    result = race("pusht", out=out)
    assert (out / "race.png").stat().st_size > 10_000 and (out / "race.md").read_text().startswith("| method |")
    rows = {r["method"]: r for r in race_rows("pusht", Path("models"), Path("."))}
    assert set(result["methods"]) == set(rows)
    held = read_summary(Path(HELD_OUT["pusht"][0]) / "summary.csv")
    for name, folder in stored_learners("pusht", Path("models")):
        runs = [json.loads((d / "run.json").read_text()) for d in seed_dirs(folder)]
        assert rows[name]["seeds"] == len(runs)
        assert rows[name]["env_steps"] == pytest.approx(np.mean([r["env_steps"] for r in runs]))
        low, high = rows[name]["validation_ci"]
        assert 0 <= low <= rows[name]["validation_end"] <= high <= 1
    planners = [r for r in rows.values() if r["library"] == "planner"]
    assert planners and all(r["training_s"] == float(held[r["method"]]["planning_s_per_task"]) for r in planners)


def test_an_unknown_preset_is_refused_by_name(cli_error):
    assert "'ball'" in cli_error(["race", "--preset", "ball"])
