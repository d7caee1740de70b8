"""Shared fixtures: jitted functions are built once per session (compiles cost seconds).

The suite starts with an empty JAX persistent compilation cache of its own (unless
``$LOGPUSH_COMPILE_CACHE`` names one), shared by the pytest-xdist workers and by every
process the tests start (Ray workers, spawned env workers, fresh interpreters), so that a
kernel one of them compiled is not compiled again by the others.  It is set here, before
JAX is imported."""
import os
import tempfile
from pathlib import Path

from agents.executor import CACHE_VARIABLE, cache_env


def _suite_cache() -> str:
    """One new directory per test run (the xdist workers of a run share it)."""
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if run is None:
        return tempfile.mkdtemp(prefix="logpush-test-jax-cache-")
    path = Path(tempfile.gettempdir()) / f"logpush-test-jax-cache-{run}"
    path.mkdir(exist_ok=True)
    return str(path)


# XLA's CPU backend without its costly optimisation passes and with its older (non-MLIR)
# fusion emitters: the suite's time is mostly compiles, which the first two flags cut by
# about a third and the third by a third again; results agree to rounding (the product and
# the benchmarks run at XLA's defaults).
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true "
                      "--xla_cpu_use_fusion_emitters=false")
if CACHE_VARIABLE not in os.environ:
    os.environ[CACHE_VARIABLE] = _suite_cache()
os.environ.update(cache_env(os.environ[CACHE_VARIABLE]))

import gymnasium  # noqa: E402  (after the cache variables)
import jax  # noqa: E402
import pytest  # noqa: E402

import logpush_env  # noqa: F401  (turns on float64, registers the envs)
from logpush_env.dynamics import step
from logpush_env.params import PRESETS, preset


@pytest.fixture(scope="session")
def jit_step():
    """step(params, q, u, sigma0=None) jitted once (params are a pytree argument)."""
    return jax.jit(step)


@pytest.fixture(scope="session")
def batch_step():
    """step vmapped over (q, u) for one params object, jitted once."""
    return jax.jit(jax.vmap(step, in_axes=(None, 0, 0)))


@pytest.fixture(scope="module")
def box_env():
    """A standard box env, shared by the tests of one module."""
    env = gymnasium.make("logpush_env/PushBox-v0")
    yield env
    env.close()


@pytest.fixture(params=PRESETS)
def params(request):
    return preset(request.param)


@pytest.fixture
def cli_error(capsys):
    """Run ``logpush`` with ``argv`` expecting bad input: returns its error line
    (``logpush <command>: error: ...``, the last line printed) after checking exit status 2
    and that no traceback was printed."""
    from logpush_env.cli import main

    def run(argv):
        capsys.readouterr()
        with pytest.raises(SystemExit) as ended:
            main(argv)
        err = capsys.readouterr().err.strip()
        assert ended.value.code == 2 and "Traceback" not in err, err
        last = err.splitlines()[-1]  # argparse's own errors print the usage line before it
        assert last.startswith(f"logpush {argv[0]}: error: "), err
        return last

    return run


@pytest.fixture(scope="session")
def local_sweep(tmp_path_factory):
    """Two seeds (3, then 1) of a tiny PPO run on the box, one after another in this process,
    through ``logpush train --seeds``: (the sweep's folder, its summary)."""
    from test_agents import run_cli

    out = tmp_path_factory.mktemp("sweep") / "box_ppo"
    summary = run_cli("train", "--algo", "ppo", "--env", "logpush_env/PushBox-v0", "--timesteps", 512, "--n-envs", 2,
                      "--seeds", 3, 1, "--eval-freq", 256, "--eval-tasks", 2, "--out", out, "--no-progress",
                      "--hp", "n_steps=64", "--hp", "batch_size=64", "--hp", "n_epochs=1")
    return out, summary


@pytest.fixture
def kill_and_rerun():
    """``run(argv, marker, kills, seed)``: start the command ``argv`` ``kills`` times, each
    SIGKILLed at a random moment (up to 0.3 s) after the file ``marker`` exists; returns how
    many processes were killed before they ended (the fault tests' real kills)."""
    import signal
    import subprocess
    import time

    import numpy as np

    def run(argv, marker, kills: int, seed: int) -> int:
        rng, killed = np.random.default_rng(seed), 0
        for _ in range(kills):
            process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            while process.poll() is None and not marker.is_file():
                time.sleep(0.02)
            time.sleep(float(rng.uniform(0.0, 0.3)))
            if process.poll() is None:
                os.kill(process.pid, signal.SIGKILL)
                killed += 1
            process.wait()
        return killed

    return run


# modules whose long tests share nothing in-process (each runs its own mission, or kills and reruns
# its own command): left ungrouped, so that those tests spread over the workers
UNGROUPED = {"test_mission", "test_resume"}


def pytest_collection_modifyitems(items):
    """Each test module not given an ``xdist_group`` of its own is one group (``--dist
    loadgroup`` keeps it on one worker): its module fixtures are built, and the functions
    that it jits are traced and compiled, in one process rather than in each."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None and item.module.__name__ not in UNGROUPED:
            item.add_marker(pytest.mark.xdist_group(f"module {item.module.__name__}"))
