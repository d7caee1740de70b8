"""Fail fast, never hang, when the envs meet worker processes.

A process forked after JAX started its CPU backend deadlocks in XLA on its first
JAX call.  Gymnasium's ``AsyncVectorEnv`` forks by default on Linux (after making one
env in the parent, so JAX has always started by then), and SB3's ``SubprocVecEnv``
can be told to fork.  ``check_not_forked`` (called by every env constructor) raises
a ``RuntimeError`` that names the fix instead: in the parent, when it is called
while an ``AsyncVectorEnv`` with a forking context is being built; in a child
forked after JAX started, before any JAX call.
"""
from __future__ import annotations

import multiprocessing
import os
import sys

from jax._src import xla_bridge

FIX = (
    "use the native vector env, gymnasium.make_vec(env_id, num_envs=N) (one jitted call for all copies, "
    "the fast path), or start the workers with spawn: gymnasium.make_vec(env_id, num_envs=N, "
    "vectorization_mode='async', vector_kwargs={'context': 'spawn'}) or SubprocVecEnv(env_fns, start_method='spawn')"
)

_forked_after_jax = False


def _mark_child() -> None:
    global _forked_after_jax
    _forked_after_jax = xla_bridge.backends_are_initialized()


os.register_at_fork(after_in_child=_mark_child)


def _forking_async_vector_env() -> bool:
    """Whether a Gymnasium AsyncVectorEnv that will fork its workers is being built up the stack."""
    frame = sys._getframe(1)
    while frame is not None:
        owner = frame.f_locals.get("self")
        if type(owner).__name__ == "AsyncVectorEnv" and frame.f_code.co_name == "__init__":
            context = getattr(owner, "context", None)
            return (context or multiprocessing.get_start_method()) == "fork"
        frame = frame.f_back
    return False


def check_not_forked() -> None:
    """Raise a RuntimeError naming the fix where a LogPush env would deadlock."""
    if _forked_after_jax:
        raise RuntimeError(f"a LogPush env was made in a process forked after JAX started, where XLA deadlocks; {FIX}")
    if _forking_async_vector_env():
        raise RuntimeError(
            f"gymnasium's AsyncVectorEnv forks its workers, and a process forked after JAX started deadlocks; {FIX}"
        )
