"""Learning-curve plots: a sweep directory is read as its seeds, and its bold curve is the
mean over seeds at the evaluations every seed reached."""
import csv
import json

import numpy as np
import pytest

from agents.evaluation.curves import mean_curve, plot_learning_curves, read_runs, run_label

FIELDS = ("timesteps", "wall_time_s", "success_rate", "final_coverage_mean")


def fake_run(path, seed, successes, net=(256, 256)):
    path.mkdir(parents=True)
    run = dict(algo="ppo", preset="pusht", rho=1e-4, curriculum=None, seed=seed, eval_suite="pusht/validation",
               hyperparams=dict(policy_kwargs=dict(net_arch=list(net))))
    (path / "run.json").write_text(json.dumps(run))
    with (path / "evaluations.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(FIELDS)
        for i, success in enumerate(successes):
            writer.writerow([(i + 1) * 1000, (i + 1) * 10.0 + seed, success, 0.5 + success / 2])


@pytest.fixture
def sweep_and_run(tmp_path):
    fake_run(tmp_path / "sweep" / "seed_0", 0, [0.0, 0.5, 1.0])
    fake_run(tmp_path / "sweep" / "seed_1", 1, [0.2, 0.3])  # stopped one evaluation earlier
    fake_run(tmp_path / "single", 0, [0.1, 0.2, 0.4], net=(64, 64))
    return tmp_path / "sweep", tmp_path / "single"


def test_a_sweep_is_read_as_its_seeds_and_averaged_where_all_reached(sweep_and_run):
    sweep, single = sweep_and_run
    groups = read_runs([sweep, single])
    assert [len(g) for g in groups] == [2, 1] and [run["seed"] for run, _ in groups[0]] == [0, 1]
    steps, mean = mean_curve(groups[0], "success_rate")
    assert steps == [1000, 2000]
    np.testing.assert_allclose(mean, [0.1, 0.4])
    wall, _ = mean_curve(groups[0], "success_rate", "wall_time_s")
    np.testing.assert_allclose(wall, [10.5, 20.5])
    assert run_label(groups[0][0][0]) == "ppo 256x256, rho 1e-04" and run_label(groups[1][0][0]).startswith("ppo 64x64")


def test_the_plot_is_written(sweep_and_run, tmp_path):
    path = plot_learning_curves(sweep_and_run, tmp_path / "out" / "curves.png")
    assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_coverage_curve_is_drawn_and_an_unknown_curve_refused(sweep_and_run, tmp_path):
    _, mean = mean_curve(read_runs([sweep_and_run[0]])[0], "final_coverage_mean")
    np.testing.assert_allclose(mean, [0.55, 0.7])
    path = plot_learning_curves(sweep_and_run, tmp_path / "coverage.png", key="final_coverage_mean")
    assert path.is_file()
    with pytest.raises(ValueError, match="unknown curve 'return'"):
        plot_learning_curves(sweep_and_run, tmp_path / "x.png", key="return")
