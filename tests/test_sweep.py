"""Seed sweeps through the executor (in-process and local Ray), their evaluation over
seeds, and the refusal of bad arguments (in subprocesses where a hang is possible)."""
import importlib.util
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from test_agents import run_cli

from agents.evaluation.runs import seed_dirs
from agents.executor import (
    CACHE_VARIABLE,
    check_reachable,
    chunks,
    compile_cache_dir,
    environment,
    run_jobs,
)
from agents.rl.sweep import sweep
from agents.seed_sweep import check_seeds

BOX = "logpush_env/PushBox-v0"
# 2 copies and 2 evaluation tasks: one batch shape, so each process compiles the step once
TINY = dict(n_envs=2, eval_freq=256, n_eval_tasks=2, overrides=dict(n_steps=64, batch_size=64, n_epochs=1))
HAVE_RAY = importlib.util.find_spec("ray") is not None

torch.set_num_threads(1)
# one xdist worker runs this module and tests/test_ray.py (--dist loadgroup): they share local_sweep
pytestmark = pytest.mark.xdist_group("sweep")


def files(folder):
    return sorted((p.relative_to(folder), p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file())


def policy_parameters(run_dir):
    return torch.nn.utils.parameters_to_vector(PPO.load(run_dir / "model.zip", device="cpu").policy.parameters())


def test_sweep_writes_one_ordinary_run_per_seed(local_sweep):
    out, summary = local_sweep
    assert summary["seeds"] == [3, 1] and summary["executor"] == "local"
    assert [r["seed"] for r in summary["runs"]] == [3, 1] and all(r["env_steps"] == 512 for r in summary["runs"])
    assert json.loads((out / "sweep.json").read_text()) == summary
    assert seed_dirs(out) == [out / "seed_1", out / "seed_3"]
    for run in seed_dirs(out):
        assert json.loads((run / "run.json").read_text())["seed"] == int(run.name[5:])
        assert (run / "model.zip").is_file() and (run / "vecnormalize.pkl").is_file()
    assert not torch.equal(policy_parameters(out / "seed_1"), policy_parameters(out / "seed_3"))
    assert seed_dirs(out / "seed_1") == []  # a single run is not a sweep


def test_evaluate_a_sweep_per_seed_and_aggregated(local_sweep, tmp_path):
    out, _ = local_sweep
    before = files(out)
    result = run_cli("evaluate", "--model", out, "--n-tasks", 2, "--out", tmp_path, "--no-progress")
    assert files(out) == before  # evaluating stored models writes nothing into them
    assert result["suite"] == "box/test" and result["seeds"] == [1, 3]
    rates = [r["success_rate"] for r in result["per_seed"]]
    assert [r["n_tasks"] for r in result["per_seed"]] == [2, 2]
    assert result["success_rate"]["mean"] == pytest.approx(np.mean(rates))
    assert result["success_rate"]["n_runs"] == 2
    for seed in (1, 3):
        assert (tmp_path / f"seed_{seed}" / "eval_box_test.csv").is_file()
    assert (tmp_path / "performance_profile.png").is_file()
    assert json.loads((tmp_path / "summary.json").read_text())["seeds"] == [1, 3]


@pytest.mark.parametrize("kwargs, match", [
    (dict(seeds=[]), "at least one seed"),
    (dict(seeds=[0, 2, 0]), r"distinct, got \[0\]"),
    (dict(seeds=[1, -1]), "-1"),
    (dict(seeds=[0.5]), "0.5"),
    (dict(algo="dqn"), "'dqn'"),
    (dict(env_id="PushHex-v0"), "'PushHex-v0'"),
    (dict(timesteps=0), "timesteps"),
    (dict(executor="dask"), "'dask'"),
    (dict(workers=0), "workers must be an integer >= 1, got 0"),
    (dict(address="127.0.0.1:1"), "needs executor='ray'"),
    (dict(overrides={"n_step": 3}), "'n_step'"),
])
def test_bad_sweep_arguments_are_refused_before_any_job(tmp_path, kwargs, match):
    args = {**dict(algo="ppo", env_id=BOX, timesteps=1024, out=tmp_path / "bad", seeds=[0, 1], progress=False),
            **kwargs}
    with pytest.raises(ValueError, match=match):
        sweep(**args)
    assert not (tmp_path / "bad").exists()


def test_no_seeds_on_the_command_line(tmp_path):
    with pytest.raises(ValueError, match="at least one seed"):
        run_cli("train", "--algo", "ppo", "--env", BOX, "--timesteps", 64, "--seeds", "--out", tmp_path)
    assert check_seeds(np.arange(3)) == [0, 1, 2]


def closed_port() -> int:
    """A loopback port that nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_bad_addresses_are_named():
    address = f"ray://127.0.0.1:{closed_port()}"
    with pytest.raises(ValueError, match=f"no Ray cluster answers at '{address}' within 1 s"):
        check_reachable(address, timeout_s=1.0)
    with pytest.raises(ValueError, match="HOST:PORT or ray://HOST:PORT, got '127.0.0.1'"):
        check_reachable("127.0.0.1")


@pytest.mark.skipif(not HAVE_RAY, reason="Ray is not installed (the scale extra)")
def test_an_address_that_does_not_answer_fails_within_seconds():
    address = f"127.0.0.1:{closed_port()}"
    code = (f"from agents.executor import run_jobs; run_jobs(print, [{{}}], executor='ray', address={address!r}, "
            "progress=False)")
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert time.perf_counter() - start < 45
    assert done.returncode != 0 and "ValueError" in done.stderr
    assert f"no Ray cluster answers at {address!r}" in done.stderr


def test_the_compilation_cache_directory_and_its_opt_out(tmp_path, monkeypatch):
    monkeypatch.delenv(CACHE_VARIABLE, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compile_cache_dir() == str(tmp_path / "logpush" / "jax")
    assert compile_cache_dir(local=False) is None  # a cluster's nodes may not share the path
    assert compile_cache_dir(False) is None and compile_cache_dir(tmp_path / "c", local=False) == str(tmp_path / "c")
    monkeypatch.setenv(CACHE_VARIABLE, "off")
    assert compile_cache_dir() is None
    monkeypatch.setenv(CACHE_VARIABLE, str(tmp_path / "mine"))
    assert compile_cache_dir(local=False) == str(tmp_path / "mine")
    with pytest.raises(ValueError, match="compile_cache must be a directory, False or None, got True"):
        compile_cache_dir(True)
    # a local instance's workers inherit the cache's variables from the environment of ray.init, restored after it
    monkeypatch.setenv(CACHE_VARIABLE, "before")
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)
    with environment({CACHE_VARIABLE: "inside", "JAX_COMPILATION_CACHE_DIR": str(tmp_path)}):
        assert os.environ[CACHE_VARIABLE] == "inside" and os.environ["JAX_COMPILATION_CACHE_DIR"] == str(tmp_path)
    assert os.environ[CACHE_VARIABLE] == "before" and "JAX_COMPILATION_CACHE_DIR" not in os.environ


def test_tasks_are_cut_into_jobs_in_order():
    assert chunks(range(5), 2) == [[0, 1], [2, 3], [4]]
    assert chunks(range(3)) == [[0, 1, 2]] and chunks([], 4) == []
    with pytest.raises(ValueError, match="tasks per job must be an integer >= 1, got 2.5"):
        chunks(range(3), 2.5)


def test_spawned_worker_processes_run_the_jobs_in_order_with_the_cache():
    """``executor="processes"`` (the mission's): results in the jobs' order, from fresh
    processes that were given this suite's compilation cache and one thread each; a job's
    error is raised here."""
    jobs = [{"key": "JAX_COMPILATION_CACHE_DIR"}, {"key": "OMP_NUM_THREADS"}, {"key": "LOGPUSH_NO_SUCH_VARIABLE"}]
    seen, before = [], os.environ.get("OMP_NUM_THREADS")
    results = run_jobs(os.getenv, jobs, executor="processes", workers=2, progress=False,
                       on_result=lambda i, result: seen.append(i))
    assert results == [compile_cache_dir(), "1", None] and sorted(seen) == [0, 1, 2]
    assert os.environ.get("OMP_NUM_THREADS") == before  # this process's variables are restored
    with pytest.raises(TypeError, match="unexpected keyword argument 'nokey'"):  # a job's error, in this process
        run_jobs(os.getenv, [{"nokey": 1}], executor="processes", workers=1, progress=False)


def spawned_workers(pid: int) -> list:
    """The multiprocessing spawn workers whose parent is ``pid`` (Linux's /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            if parent == pid and b"spawn_main" in (stat.parent / "cmdline").read_bytes():
                found.append(int(stat.parent.name))
        except OSError:  # the process ended while listed
            continue
    return found


def running(pid: int) -> bool:
    """Whether ``pid`` is a process that has not ended (a zombie has)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the parent-death signal is Linux's")
def test_a_killed_run_leaves_no_worker_computing_on():
    """SIGKILL the process that runs jobs on spawned workers: its worker, in the middle of a
    60 s job, ends within seconds instead of finishing it as an orphan."""
    code = ("import functools, time; from agents.executor import run_jobs; "
            "run_jobs(functools.partial(time.sleep, 60), [{}], executor='processes', workers=1, progress=False)")
    run = subprocess.Popen([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[1])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not spawned_workers(run.pid):
        time.sleep(0.2)
    workers = spawned_workers(run.pid)
    assert workers, "no worker started"
    time.sleep(2.0)  # into its job
    run.kill()
    run.wait()
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and any(running(w) for w in workers):
        time.sleep(0.2)
    assert not [w for w in workers if running(w)]
