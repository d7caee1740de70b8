"""Shared fixtures: jitted functions are built once per session (compiles cost seconds)."""
import gymnasium
import jax
import pytest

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
