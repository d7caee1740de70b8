"""Running plans and controllers in the env: the shared execution loop, and a job of
seeded tasks for the executor (``run_tasks``)."""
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


def run_tasks(env_id: str, make_controller, seeds, episode, env_kwargs: dict | None = None) -> list:
    """One job of independent tasks, for ``agents.executor.run_jobs``: a fresh env
    (``gymnasium.make(env_id, **env_kwargs)``) and controller (``make_controller(env)``), then
    ``episode(env, controller, seed)`` for each of ``seeds`` in order; returns their results.
    The env and controller are built once per job, so a job of several seeds gives the same
    results as those seeds one per job.  ``make_controller`` and ``episode`` must pickle
    (module-level functions or ``functools.partial`` of them) to run on Ray."""
    import gymnasium as gym

    import logpush_env  # noqa: F401  (registers the ids in a fresh worker)

    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        controller = make_controller(env)
        return [episode(env, controller, int(seed)) for seed in seeds]
    finally:
        env.close()


def planner_controller(env, name: str, options: dict | None = None, open_loop: bool = False):
    """``planners.make_controller(name, env, **options)``, wrapped in ``OpenLoop`` when
    ``open_loop`` (a picklable factory: ``functools.partial(planner_controller, name=...)``)."""
    from .controller import OpenLoop
    from .factory import make_controller

    controller = make_controller(name, env, **(options or {}))
    return OpenLoop(controller) if open_loop else controller


def controller_task(env, controller, seed: int, max_steps: int) -> dict:
    """Task ``seed`` (the env reset with it) run by a planner ``controller`` for at most
    ``max_steps`` steps: the final ``info`` (``success``, ``coverage``, ``pos_error`` m,
    ``angle_error`` rad), ``steps``, ``plans``, ``plans_ok`` (converged IPOPT solves; shooting
    plans always count), ``plan_time_s`` and, for IPOPT, ``iterations`` and ``solve_s``
    (IPOPT's own time in the kept plans; None for shooting plans)."""
    env.reset(seed=seed)
    episode = run_controller(env, env.unwrapped.q, env.unwrapped.goal, controller, max_steps)
    plans, info = controller.plans, episode.info
    ipopt = all(hasattr(p, "rounds") for p in plans)
    return dict(
        success=bool(info["is_success"]), coverage=float(info["coverage"]), pos_error=float(info["pos_error"]),
        angle_error=float(info["angle_error"]), steps=episode.steps, plans=len(plans),
        plans_ok=sum(bool(getattr(p, "success", True)) for p in plans), plan_time_s=float(controller.planning_time_s),
        iterations=sum(p.iterations for p in plans) if ipopt else None,
        solve_s=sum(r.time_s for p in plans for r in p.rounds) if ipopt else None,
    )
