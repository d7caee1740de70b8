"""``plan``: contact-implicit trajectory optimization with rho continuation."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from logpush_env.functional import default_goal

from .initial_guess import heuristic_guess, zero_guess
from .options import PlanOptions, make_options
from .schedule import rounds
from .transcription import build


@dataclass
class RoundStats:
    """One IPOPT round: rho (N m), smoothing (m), iterations, final cost, constraint
    violation (max |g| residual, m), solve time (s), the solver's status, success (IPOPT's
    ``Solve_Succeeded``; fatrop's success flag), acceptable (IPOPT stopped at its
    acceptable tolerances instead: counted apart, not as success), and the
    per-iteration history (``cost``, ``violation`` lists) for convergence plots."""

    rho: float
    smoothing: float
    iterations: int
    cost: float
    violation: float
    time_s: float
    status: str
    success: bool
    acceptable: bool = False
    history: dict = field(default_factory=dict, repr=False)


@dataclass
class PlanResult:
    """A plan.  actions (N, 2): env actions (u / u_max); controls (N, 2): u, m;
    states (N+1, nq); sigma (N, n_rows), or (N, 2 n_rows) with ``complementarity="relaxed"``
    (gap block, then force block); goal (3,) as planned (angle: the copy nearest the
    start); rounds: per-round statistics; status: the last round's status (or the
    error); success: the last round converged; wall_time_s: total, guess included."""

    actions: np.ndarray
    controls: np.ndarray
    states: np.ndarray
    sigma: np.ndarray
    goal: np.ndarray
    rounds: List[RoundStats]
    status: str
    success: bool
    wall_time_s: float

    @property
    def iterations(self) -> int:
        return sum(r.iterations for r in self.rounds)


def target_goal(params, start, goal) -> np.ndarray:
    """The goal (x, y, theta) with theta replaced by its copy (mod 2 pi) nearest the start angle."""
    goal = np.asarray(goal, float).copy()
    if goal.shape == (2,):
        goal = np.append(goal, params.fixed_angle)
    if goal.shape != (3,) or not np.all(np.isfinite(goal)):
        raise ValueError(f"goal must be a finite (x, y, theta) or (x, y), got {goal!r}")
    if params.rotation:
        goal[2] += 2 * math.pi * round((start[4] - goal[2]) / (2 * math.pi))
    return goal


def task_goal(env, start) -> np.ndarray:
    """The goal the planners aim at in ``env`` from ``start``: the env's goal when it samples
    goals at reset, else the standard one; its angle the copy nearest the start's."""
    base = env.unwrapped
    goal = base.goal if base.config.random_goal else default_goal(base.params)
    return target_goal(base.params, start, goal)


def plan(env, start=None, goal=None, guess=None, options: Optional[PlanOptions] = None, **changes) -> PlanResult:
    """Plan ``options.horizon`` steps in ``env`` (its model, on the smoothed geometry of
    ``options.smoothing`` / ``final_smoothing``, and by default its rho) from ``start``
    (nq,; default: the env's current q) to ``goal`` (x, y[, theta]; default: the env's goal).

    ``guess``: (states (N+1, nq), controls (N, 2), sigma (N, n_rows), or (N, 2 n_rows)
    for the relaxed variant, which starts sigma_lambda at -sigma when given one block)
    to warm-start from instead of the heuristic.  ``options`` (a ``PlanOptions``) with ``changes``
    (option names as keywords, e.g. ``horizon=40``).  A solver that
    fails or stops at its cap gives a result with ``success=False`` and its status.
    """
    opts = make_options(options, **changes)
    clock = time.perf_counter()
    base = env.unwrapped
    params = base.params
    if params.substeps != 1:
        raise ValueError(f"IPOPT transcribes one contact solve per step; the model has substeps={params.substeps}")
    start = np.asarray(base.q if start is None else start, float)
    if start.shape != (params.nq,) or not np.all(np.isfinite(start)):
        raise ValueError(f"start must be a finite array of shape ({params.nq},), got {start!r}")
    goal = task_goal(env, start) if goal is None else target_goal(params, start, goal)
    schedule = rounds(opts.schedule, float(params.rho if opts.final_rho is None else opts.final_rho))
    final_smoothing = params.smoothing if opts.final_smoothing is None else opts.final_smoothing
    smoothing = [opts.smoothing] * (len(schedule) - 1) + [final_smoothing]
    if guess is None:
        first = params.replace(rho=schedule[0], smoothing=smoothing[0])
        if opts.initial_guess == "rollout":
            guess = heuristic_guess(first, start, goal, opts.horizon, opts.sigma_bound)
        else:
            guess = zero_guess(params, start, opts.horizon)
    states, controls, sigma = (np.array(a, float) for a in guess)
    if states.shape != (opts.horizon + 1, params.nq) or controls.shape != (opts.horizon, 2):
        raise ValueError(f"guess has shapes {states.shape}, {controls.shape}; the horizon is {opts.horizon}")
    states[0] = start
    lbx_start = slice(0, params.nq)
    x0, lam_x, lam_g = None, None, None
    stats: List[RoundStats] = []
    status, success = "not run", False
    for i, rho in enumerate(schedule):
        problem = build(params.replace(smoothing=smoothing[i]), opts, opts.max_iter if i == 0 else opts.max_iter_later)
        layout = problem.layout
        if i > 0:
            sigma = layout.shift(sigma, schedule[i - 1], rho)
        x0 = layout.pack(states, np.clip(controls, -params.u_max, params.u_max), np.clip(sigma, -opts.sigma_bound, opts.sigma_bound))
        lbx, ubx = problem.lbx.copy(), problem.ubx.copy()
        lbx[lbx_start] = ubx[lbx_start] = start
        args = dict(x0=x0, p=np.concatenate([[rho], goal]), lbx=lbx, ubx=ubx, lbg=problem.lbg, ubg=problem.ubg)
        if lam_g is not None:
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        tic = time.perf_counter()
        try:
            sol = problem.solver(**args)
        except RuntimeError as error:  # CasADi raises on evaluation errors (NaN, inf)
            status, success = f"error: {error}", False
            stats.append(RoundStats(rho, smoothing[i], 0, math.nan, math.nan, time.perf_counter() - tic, status, False))
            break
        info = problem.solver.stats()
        x = np.asarray(sol["x"]).ravel()
        g = np.asarray(sol["g"]).ravel()
        violation = float(np.max(np.maximum(problem.lbg - g, 0) + np.maximum(g - problem.ubg, 0)))
        status = str(info.get("return_status", "unknown"))
        acceptable = status == "Solved_To_Acceptable_Level"
        success = bool(info.get("success", False)) and not acceptable
        history = info.get("iterations", {})
        stats.append(
            RoundStats(
                rho=rho,
                smoothing=smoothing[i],
                iterations=int(info.get("iter_count", 0)),
                cost=float(sol["f"]),
                violation=violation,
                time_s=time.perf_counter() - tic,
                status=status,
                success=success,
                acceptable=acceptable,
                history={"cost": list(history.get("obj", [])), "violation": list(history.get("inf_pr", []))},
            )
        )
        if not np.all(np.isfinite(x)):
            status, success = "non-finite solution", False
            break
        states, controls, sigma = layout.unpack(x)
        lam_x, lam_g = np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()
    actions = np.clip(controls / params.u_max, -1.0, 1.0)  # IPOPT may overshoot a bound by its tolerance
    return PlanResult(
        actions=actions,
        controls=actions * params.u_max,
        states=states,
        sigma=sigma,
        goal=goal,
        rounds=stats,
        status=status,
        success=success,
        wall_time_s=time.perf_counter() - clock,
    )
