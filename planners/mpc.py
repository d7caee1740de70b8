"""Receding-horizon execution of the planner, as a policy for an ordinary reset/step loop."""
from __future__ import annotations

from typing import Optional

import numpy as np

from .controller import RecedingHorizonController
from .checks import check_int
from .options import PlanOptions, make_options
from .plan import PlanResult, plan


def shifted_guess(result: PlanResult, start: int, horizon: int):
    """The tail of ``result`` from step ``start``, padded to ``horizon`` steps by
    holding the last state (zero control, last sigma): (states, controls, sigma)."""
    states, controls, sigma = result.states[start:], result.controls[start:], result.sigma[start:]
    pad = horizon - len(controls)
    if pad > 0:
        states = np.vstack([states, np.repeat(states[-1:], pad, axis=0)])
        controls = np.vstack([controls, np.zeros((pad, 2))])
        sigma = np.vstack([sigma, np.repeat(result.sigma[-1:], pad, axis=0)])
    return states[: horizon + 1], controls[:horizon], sigma[:horizon]


class MPCController(RecedingHorizonController):
    """Shrinking-horizon MPC: the first plan runs the full rho schedule over
    ``options.horizon`` steps; every ``replan_every`` steps it re-plans from the env's
    current state over the steps left of the horizon (at least ``min_horizon``, so it
    keeps acting after the horizon): one round at the final rho warm-started from the
    shifted tail of its last plan and, with ``fresh`` (default), also the full schedule
    from a fresh heuristic guess; it keeps the converged candidate of lower cost (both
    solve the same final problem, so their costs compare).  Why fresh: a warm start
    stays in the basin of its first plan; on the development tasks the fresh candidate
    got the pusher out of a stalled first plan (box, push-T without rotation: 9/10 ->
    10/10 successes at replan_every=10) for about twice the planning time.  Why 10
    steps: push-T 9/10 -> 10/10 against 20.  ``act(obs) -> action``; ``reset()``
    forgets the plan.  ``plans`` holds this episode's chosen ``PlanResult`` s, their
    ``wall_time_s`` including the candidates not kept."""

    def __init__(
        self, env, replan_every: int = 10, min_horizon: int = 20, fresh: bool = True, options: Optional[PlanOptions] = None, **changes
    ):
        check_int("min_horizon", min_horizon)
        if not isinstance(fresh, bool):
            raise ValueError(f"fresh must be True or False, got {fresh!r}")
        self.fresh = fresh
        self.options = make_options(options, **changes)
        self.min_horizon = min_horizon
        super().__init__(env, replan_every)

    def _replan(self) -> PlanResult:
        q = self.env.unwrapped.q
        if self._plan is None:
            result = plan(self.env, q, options=self.options)
        else:
            horizon = max(self.options.horizon - self._steps, self.min_horizon)
            rho = self.options.final_rho or self.env.unwrapped.rho
            guess = shifted_guess(self._plan, self._index, horizon)
            candidates = [plan(self.env, q, guess=guess, options=self.options.replace(horizon=horizon, schedule=(rho,)))]
            if self.fresh:
                candidates.append(plan(self.env, q, options=self.options.replace(horizon=horizon)))
            result = min([c for c in candidates if c.success] or candidates, key=lambda c: c.rounds[-1].cost)
            result.wall_time_s = sum(c.wall_time_s for c in candidates)
        return result  # a failed solve still returns finite actions (its last iterate or guess)
