"""Gymnasium corners: pickling, and worker processes (never a hang)."""
import copy
import pickle
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest


@pytest.mark.parametrize("obs_type", ["state", "pixels"])
def test_env_pickles_with_its_state(obs_type):
    env = gym.make("logpush_env/PushT-v0", obs_type=obs_type, rho=1e-3)
    for clone_of in (lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy):
        env.reset(seed=3)
        for _ in range(5):
            env.step(np.array([0.3, -0.8]))
        clone = clone_of(env)
        inner = clone.unwrapped
        np.testing.assert_array_equal(inner.q, env.unwrapped.q)
        np.testing.assert_array_equal(inner.sigma, env.unwrapped.sigma)  # the solver's warm start
        np.testing.assert_array_equal(inner.goal, env.unwrapped.goal)
        assert inner.rho == 1e-3
        a, b = env.step(np.array([0.5, 0.5])), clone.step(np.array([0.5, 0.5]))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        # the RNG travels too: an unseeded reset draws the same task
        np.testing.assert_array_equal(env.reset()[0], clone.reset()[0])


def test_vector_env_pickles():
    env = gym.make_vec("logpush_env/PushBox-v0", num_envs=3)
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    actions = np.full((3, 2), 0.4)
    np.testing.assert_array_equal(env.step(actions)[0], clone.step(actions)[0])


def run_script(body: str, timeout: float) -> subprocess.CompletedProcess:
    """Run ``body`` in a fresh interpreter (a main guard, as spawn needs)."""
    script = "def main():\n" + textwrap.indent(textwrap.dedent(body), "    ") + "\nif __name__ == '__main__':\n    main()\n"
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout)


FORK = """
import time, gymnasium as gym, logpush_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv
start = time.perf_counter()
try:
    gym.make_vec("logpush_env/PushBox-v0", num_envs=2, vectorization_mode="async")
except RuntimeError as error:
    assert "context" in str(error) and "spawn" in str(error), error
    print("async:", time.perf_counter() - start)
gym.make("logpush_env/PushBox-v0").reset(seed=0)  # JAX has started in this process
start = time.perf_counter()
try:
    make_vec_env("logpush_env:logpush_env/PushBox-v0", n_envs=1, vec_env_cls=SubprocVecEnv,
                 vec_env_kwargs={"start_method": "fork"}).reset()
except (EOFError, BrokenPipeError, ConnectionError) as error:
    print("sb3 fork:", type(error).__name__, time.perf_counter() - start)
"""

SPAWN = """
import numpy as np, gymnasium as gym, logpush_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv
envs = gym.make_vec("logpush_env/PushBox-v0", num_envs=2, vectorization_mode="async",
                    vector_kwargs={"context": "spawn"})
native = gym.make_vec("logpush_env/PushBox-v0", num_envs=2)
a, b = envs.reset(seed=4)[0], native.reset(seed=4)[0]
actions = np.array([[1.0, 0.0], [0.0, -1.0]])
np.testing.assert_allclose(envs.step(actions)[0], native.step(actions)[0], atol=1e-6)
envs.close()
sb3 = make_vec_env("logpush_env:logpush_env/PushBox-v0", n_envs=1, vec_env_cls=SubprocVecEnv)
sb3.seed(4)
np.testing.assert_allclose(sb3.reset()[0], a[0], atol=1e-6)
sb3.close()
print("ok")
"""


@pytest.fixture(scope="module")
def workers():
    """The two worker checks below, one after the other in one fresh interpreter (its start
    and first env step cost seconds): first forks after JAX started, then spawned workers.
    A part that raises prints its traceback and ``<part> failed``, and the next one runs."""
    body = f"""
    import traceback
    for name, code in (("fork", {FORK!r}), ("spawn", {SPAWN!r})):
        try:
            exec(compile(code, name, "exec"), {{"__name__": name}})
        except BaseException:
            traceback.print_exc()
            print(name, "failed", flush=True)
    """
    result = run_script(body, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    return result


def test_forking_workers_fail_fast_with_the_fix(workers):
    assert "fork failed" not in workers.stdout.splitlines(), workers.stderr[-2000:]
    lines = dict(line.split(":", 1) for line in workers.stdout.splitlines() if line.startswith(("async:", "sb3 fork:")))
    assert float(lines["async"]) < 5.0
    assert float(lines["sb3 fork"].split()[-1]) < 30.0
    assert "forked after JAX started" in workers.stderr  # the worker says why it stopped


def test_spawned_workers_run_the_env(workers):
    lines = workers.stdout.splitlines()
    assert "spawn failed" not in lines and "ok" in lines, workers.stderr[-2000:]
