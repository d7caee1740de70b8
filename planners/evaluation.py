"""Running plans and controllers in the env: the shared execution loop."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Episode(NamedTuple):
    """states (T+1, nq) as executed; info: the env's last info (coverage, pos_error,
    angle_error, is_success); steps: T (the loop stops when the env terminates)."""

    states: np.ndarray
    info: dict
    steps: int


def run_policy(env, start, goal, policy, max_steps: int) -> Episode:
    """Reset ``env`` to ``start`` (nq,) and ``goal`` (3,), then step ``policy(obs, t)``
    until the env terminates (success), truncates, or ``max_steps`` is reached."""
    obs, info = env.reset(options={"reset_to_state": np.asarray(start, float), "goal": np.asarray(goal, float)})
    states = [env.unwrapped.q]
    for t in range(max_steps):
        obs, _, terminated, truncated, info = env.step(policy(obs, t))
        states.append(env.unwrapped.q)
        if terminated or truncated:
            break
    return Episode(np.array(states), info, len(states) - 1)


def replay(env, start, goal, actions) -> Episode:
    """Execute open-loop ``actions`` (T, 2) from ``start``."""
    return run_policy(env, start, goal, lambda obs, t: actions[t], len(actions))


def run_controller(env, start, goal, controller, max_steps: int) -> Episode:
    """Run ``controller`` (``reset()``, ``act(obs)``) for one episode from ``start``."""
    controller.reset()
    return run_policy(env, start, goal, lambda obs, t: controller.act(obs), max_steps)
