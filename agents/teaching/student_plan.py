"""A student's own plan, for the policy-guided teacher (``planners.expert.ILQRExpert`` with
``guide_weight``): from each state, the controls that the student commands over ``horizon``
steps of the model, rolled out in the env's own step (``functional.command`` and
``functional.substepped`` at the env's parameters), the student reading the env's state
observation of each predicted state.  ``StudentPlan(student, params, config, horizon)`` is
the guide: called with states (n, nq) and goals (n, 3), it gives controls (n, horizon, 2) m.
"""
from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from logpush_env import functional as F


@lru_cache(maxsize=8)
def model_step(config: F.Config):
    """Jitted, vmapped over copies: (params, q (n, nq), sigma (n, rows), goal (n, 3), action
    (n, 2) in [-1, 1]) -> (q_next, sigma_next, the commanded pusher displacement (n, 2) m, the next
    state observation (n, n_obs))."""

    def one(params, q, sigma, goal, action):
        u = F.command(params, q, action)
        q_next, sigma_next = F.substepped(params, q, u, sigma)[:2]
        return q_next, sigma_next, u, F.observe(params, config, F.State(q_next, sigma_next, goal))

    return jax.jit(jax.vmap(one, in_axes=(None, 0, 0, 0, 0)))


@lru_cache(maxsize=8)
def observer(config: F.Config):
    """Jitted, vmapped: (params, q (n, nq), goal (n, 3)) -> state observations (n, n_obs)."""
    return jax.jit(jax.vmap(lambda p, q, goal: F.observe(p, config, F.reset_state(p, q, goal)), in_axes=(None, 0, 0)))


class StudentPlan:
    """The guide of a policy-guided teacher: ``student`` (``act(obs (n, n_obs))`` -> actions
    (n, 2) in [-1, 1], on state observations) rolled out ``horizon`` steps in the model of
    ``params`` and ``config`` (the env's); ``__call__(q, goals)`` -> controls (n, horizon, 2) m."""

    def __init__(self, student, params, config: F.Config, horizon: int):
        if getattr(student, "obs_type", "state") != "state":
            raise ValueError(f"a student's plan needs a state student, got obs_type {student.obs_type!r}")
        self.student, self.params, self.config, self.horizon = student, params, config, int(horizon)

    def __call__(self, q, goals) -> np.ndarray:
        q, goals = jnp.asarray(q, jnp.float64), jnp.asarray(goals, jnp.float64)
        sigma = jnp.zeros((len(q), self.params.n_rows))
        obs, step, controls = observer(self.config)(self.params, q, goals), model_step(self.config), []
        for _ in range(self.horizon):
            action = np.asarray(self.student.act(np.asarray(obs, np.float32)), np.float64)
            q, sigma, u, obs = step(self.params, q, sigma, goals, action)
            controls.append(np.asarray(u))
        return np.stack(controls, axis=1)
