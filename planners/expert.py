"""iLQR MPC as a batched expert: one receding-horizon iLQR per env copy, all planned in one
vmapped call (``planners.ilqr.solve``), so that it labels the states of a whole batch of
rollouts (the teacher of ``logpush demos --expert ilqr`` and of the DAgger students).

Each copy's MPC does what ``ILQRController`` does in a single env: every ``replan_every``
steps it plans ``horizon`` steps from the copy's current state from two starts (the first
plan: the heuristic push and zero controls; then its own last plan shifted by the steps
taken, and the heuristic) and keeps the plan of lower cost; between plans its action is
the plan's next one.  It shadows whatever trajectory the copy follows (the student's
actions included): a plan always starts from the state the copy is in.  With
``replan_every=1`` every label is a fresh plan's first action at that very state; with
``warm_start=False`` as well, every plan starts from the first plan's two starts, so that a
label is a function of the state and goal alone (the same state met twice gets the same label).
Plans are made at the continuation's final rho (``final_rho`` of the options, default the
preset's), executed and judged at the preset's: ``final_rho=1e-2`` is a teacher that plans on
a smoother model.  With ``guide_weight`` > 0 and a ``guide`` (a callable: states (n, nq) and
goals (n, 3) -> the controls (n, horizon, 2) m that a policy commands from them, e.g. a DAgger
student's own plan) it is policy-guided: each plan starts from the guide's controls as well as
the heuristic, and the guide term (``ilqr.guide_cost``) keeps it near them (guided policy
search, Levine and Koltun 2013; PLATO, Kahn et al. 2017).  Until a guide is set it plans unguided.
With ``smooth_samples`` = M > 1 (and fresh, state-determined labels) a label is the mean of the
labels at M translations of the whole scene (pusher and block moved together by draws of
N(0, ``smooth_sigma``^2) m per axis, the goal kept; the same draws for every state, all planned
in the one batched call): a randomised smoothing of the teacher.

``MPPIExpert`` is MPPI as such a teacher, with state-determined labels only: every label the
first control of ``iterations`` MPPI iterations from the heuristic push, with one key for every
state and step (common random numbers, ``planners.mppi.improve_batch``), so that the label is
a function of the state and goal, smoothed by the sampling.
"""
from __future__ import annotations

import time

import jax
import numpy as np

from logpush_env.params import preset as preset_params

from .checks import check_int, check_number
from .ilqr import ILQROptions, solve
from .initial_guess import heuristic_controls
from .mppi import MPPIOptions, improve_batch, model_params
from .options import updated
from .plan import target_goal


def preset_and_env(preset: str, rho: float | None):
    """The params of ``preset`` (at ``rho`` N m, default the preset's) and its env id."""
    from logpush_env.registration import ENV_IDS

    params = preset_params(preset) if rho is None else preset_params(preset, rho=rho)
    return params, next(env_id for env_id, name in ENV_IDS.items() if name == preset)


def translated_scene(q, shift) -> np.ndarray:
    """Configurations ``q`` (n, nq) with pusher and block both moved by ``shift`` (n, 2) m."""
    q = np.array(q, float)
    q[:, 0:2] += shift
    q[:, 2:4] += shift
    return q


class _BatchedPlanner:
    """What the teachers' code asks of a planner expert: it labels batches of full states."""

    batched = True
    obs_type = "state"
    iterate = "planner"

    def act(self, obs) -> np.ndarray:
        raise TypeError(f"the {self.name} expert plans from the env's full state: call act_on_states(q, goals)")


class ILQRExpert(_BatchedPlanner):
    """iLQR MPC on ``n`` copies of ``preset`` at ``rho`` (N m; the preset's by default).
    ``act_on_states(q (n, nq), goals (n, 3))`` -> actions (n, 2) in [-1, 1]; ``reset()``
    forgets the plans (call it when every copy starts a new episode).  ``planning_s``: the
    wall time of all plans so far; ``plans``: how many batched plans."""

    name = "iLQR"

    def __init__(self, preset: str, rho: float | None = None, replan_every: int = 10, warm_start: bool = True,
                 guide_weight: float = 0.0, smooth_samples: int = 1, smooth_sigma: float = 0.0, options=None, **changes):
        check_int("replan_every", replan_every)
        if not isinstance(warm_start, bool):
            raise ValueError(f"warm_start must be True or False, got {warm_start!r}")
        check_number("guide_weight", guide_weight, strict=False)
        check_int("smooth_samples", smooth_samples)
        check_number("smooth_sigma", smooth_sigma, strict=False)
        if smooth_samples > 1 and (replan_every != 1 or warm_start or guide_weight):
            raise ValueError("smooth_samples > 1 needs fresh, unguided labels: replan_every=1, warm_start=False, "
                             f"guide_weight=0 (got {replan_every!r}, {warm_start!r}, {guide_weight!r})")
        self.draws = (np.random.default_rng(0).normal(size=(int(smooth_samples), 2)) * float(smooth_sigma)
                      if smooth_samples > 1 else None)
        self.params, self.env_id = preset_and_env(preset, rho)
        self.rho, self.replan_every, self.warm_start = float(self.params.rho), int(replan_every), warm_start
        self.options = updated(ILQROptions, options, "iLQR", **changes)
        self.guide_weight, self.guide = float(guide_weight), None
        self.planning_s, self.plans = 0.0, 0
        self.reset()

    def reset(self) -> None:
        self._controls, self._index = None, 0

    def act_on_states(self, q, goals) -> np.ndarray:
        q, goals = np.asarray(q, float), np.asarray(goals, float)
        if self.draws is None:
            return self._act(q, goals)
        n, m = len(q), len(self.draws)
        moved = np.concatenate([translated_scene(q, np.broadcast_to(d, (n, 2))) for d in self.draws])
        return self._act(moved, np.tile(goals, (m, 1))).reshape(m, n, 2).mean(axis=0)

    def _act(self, q, goals) -> np.ndarray:
        n, horizon = len(q), self.options.horizon
        if self._controls is None or self._index >= min(self.replan_every, horizon):  # a short plan ends first
            self._replan(q, goals, n, horizon)
        action = self._controls[:, self._index] / self.params.u_max
        self._index += 1
        return np.clip(action, -1.0, 1.0)

    def _replan(self, q, goals, n: int, horizon: int) -> None:
        start = time.perf_counter()
        guided = self.guide is not None and self.guide_weight > 0
        reference = np.asarray(self.guide(q, goals), float) if guided else np.zeros((n, horizon, 2))
        goals = np.array([target_goal(self.params, q[i], goals[i]) for i in range(n)])
        fresh = np.array([heuristic_controls(self.params, q[i], goals[i], horizon) for i in range(n)])
        if guided:
            starts = (reference, fresh)
        elif self._controls is None or not self.warm_start:  # as ILQRController: (heuristic, zeros), then (shifted plan, heuristic)
            starts = (fresh, np.zeros_like(fresh))
        else:  # the last plan shifted by the steps taken, zero controls appended
            tail = self._controls[:, self._index :]
            starts = (np.concatenate([tail, np.zeros((n, horizon - tail.shape[1], 2))], axis=1), fresh)
        result = solve(self.params, np.concatenate([q, q]), np.concatenate([goals, goals]), np.concatenate(starts),
                       self.options, final_rho=self.options.final_rho or self.rho,
                       reference=np.concatenate([reference, reference]), w_guide=self.guide_weight if guided else 0.0)
        cost = result.cost.reshape(2, n)  # ties keep the first start, as argmin does
        self._controls = np.where((cost[1] < cost[0])[:, None, None], result.controls[n:], result.controls[:n])
        self._index = 0
        self.planning_s += time.perf_counter() - start
        self.plans += 1


class MPPIExpert(_BatchedPlanner):
    """MPPI on ``preset`` at ``rho`` (N m; the preset's by default), state-determined:
    ``act_on_states(q (n, nq), goals (n, 3))`` -> actions (n, 2) in [-1, 1], each the first
    control of ``iterations`` MPPI iterations from the heuristic push (``MPPIOptions`` by
    keyword, e.g. ``samples``, ``temperature``; the key of ``seed`` for every state).
    ``planning_s``, ``plans``: as ``ILQRExpert``'s."""

    name = "MPPI"

    def __init__(self, preset: str, rho: float | None = None, iterations: int = 20, options=None, **changes):
        check_int("iterations", iterations)
        self.params, self.env_id = preset_and_env(preset, rho)
        self.rho, self.iterations = float(self.params.rho), int(iterations)
        self.options = updated(MPPIOptions, options, "MPPI", **changes)
        self.key = jax.random.PRNGKey(self.options.seed)
        self.planning_s, self.plans = 0.0, 0

    def reset(self) -> None:
        pass  # no plan is kept: nothing to forget

    def act_on_states(self, q, goals) -> np.ndarray:
        start = time.perf_counter()
        q, horizon = np.asarray(q, float), self.options.horizon
        goals = np.array([target_goal(self.params, qi, gi) for qi, gi in zip(q, np.asarray(goals, float))])
        nominal = np.array([heuristic_controls(self.params, qi, gi, horizon) for qi, gi in zip(q, goals)])
        controls = improve_batch(model_params(self.params, self.options), self.options, q, goals, nominal, self.key,
                                 self.iterations)
        self.planning_s += time.perf_counter() - start
        self.plans += 1
        return np.clip(controls[:, 0] / self.params.u_max, -1.0, 1.0)
