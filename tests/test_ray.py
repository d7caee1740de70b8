"""The Ray executor against in-process runs: one local Ray instance (1 worker, a fresh
process; one task per job) runs a comparison, the planner suite and a PPO seed sweep, in a
subprocess with a timeout so that a hang fails the test.  Each gives the same rows, order,
numbers and models as in this process (but for wall times), and the worker got this
suite's compilation cache."""
import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from test_compare import REPO, TINY_COMPARE, TINY_SUITE, planner_suite, read_csv, rows_without_wall_times
from test_sweep import BOX, TINY, policy_parameters

from agents.compare.compare import compare
from agents.executor import compile_cache_dir

# one xdist worker runs this module and tests/test_sweep.py (--dist loadgroup): they share local_sweep
pytestmark = [pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="Ray is not installed (the scale extra)"),
              pytest.mark.xdist_group("sweep")]

SWEEP_SEEDS = [3, 1]


@pytest.fixture(scope="module")
def ray_out(tmp_path_factory):
    """The folder of the Ray runs: compare/, suite.csv, sweep/ and worker_cache.txt (the
    compilation cache directory a worker saw)."""
    out = tmp_path_factory.mktemp("ray")
    cache = compile_cache_dir()  # this suite's (conftest): kernels compiled here are not compiled again
    code = f"""
import importlib.util, os
from agents.executor import ray_session
from agents.compare.compare import compare
from agents.rl.sweep import sweep
spec = importlib.util.spec_from_file_location('planner_suite', {str(REPO / 'benchmarks' / 'planner_suite.py')!r})
suite = importlib.util.module_from_spec(spec); spec.loader.exec_module(suite)
with ray_session(workers=1, compile_cache={cache!r}) as ray:
    seen = ray.get(ray.remote(lambda: os.environ.get('JAX_COMPILATION_CACHE_DIR')).remote())
    open({str(out / 'worker_cache.txt')!r}, 'w').write(str(seen))
    compare(out={str(out / 'compare')!r}, executor='ray', workers=1, tasks_per_job=1, **{TINY_COMPARE!r})
    suite.main({TINY_SUITE + ['--out', str(out / 'suite.csv'), '--executor', 'ray', '--tasks-per-job', '1']!r})
    sweep('ppo', {BOX!r}, 512, {str(out / 'sweep')!r}, {SWEEP_SEEDS!r}, executor='ray', workers=1, progress=False,
          **{TINY!r})
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=420, cwd=REPO)
    assert done.returncode == 0, done.stderr[-3000:]
    return out


def test_the_ray_worker_uses_the_compilation_cache_it_was_given(ray_out):
    assert (ray_out / "worker_cache.txt").read_text() == compile_cache_dir()  # this suite's


def test_compare_and_planner_suite_through_ray_match_the_in_process_runs(ray_out, tmp_path, capsys):
    local = compare(out=tmp_path / "local", **TINY_COMPARE)
    assert [r["method"] for r in local["summary"]] == ["planner MPC"]
    _, rows = read_csv(tmp_path / "local" / "results.csv")
    assert [(float(r["exec_rho"]), int(r["seed"])) for r in rows] == [(1e-4, 1_000_000), (1e-4, 1_000_001),
                                                                       (1e-3, 1_000_000)]
    for name in ("results.csv", "summary.csv", "rho_sweep.csv"):
        assert rows_without_wall_times(ray_out / "compare" / name) == rows_without_wall_times(tmp_path / "local" / name)
    with np.load(ray_out / "compare" / "trajectories.npz") as ray, np.load(tmp_path / "local" / "trajectories.npz") as here:
        assert ray.files == here.files and all(np.array_equal(ray[k], here[k]) for k in here.files)
    planner_suite().main(TINY_SUITE + ["--out", str(tmp_path / "suite_local.csv")])
    capsys.readouterr()
    columns, rows = rows_without_wall_times(tmp_path / "suite_local.csv")
    assert "iterations" in columns and [(r["mode"], r["task"]) for r in rows] == [("mpc", "0"), ("open-loop", "0")]
    assert rows_without_wall_times(ray_out / "suite.csv") == (columns, rows)


def test_sweep_through_ray_matches_the_in_process_runs(ray_out, local_sweep):
    """The same two PPO jobs (a fresh worker process, 1 CPU): the same models."""
    out, _ = local_sweep
    assert json.loads((ray_out / "sweep" / "sweep.json").read_text())["executor"] == "ray"
    for seed in SWEEP_SEEDS:
        assert torch.equal(policy_parameters(ray_out / "sweep" / f"seed_{seed}"), policy_parameters(out / f"seed_{seed}"))
