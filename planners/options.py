"""Planner options with documented defaults, validated up front."""
from __future__ import annotations

import dataclasses
import math
from typing import Optional, Tuple

from .cost import CostWeights
from .schedule import check_schedule

SOLVERS = ("ipopt", "fatrop")
COMPLEMENTARITY = ("log_domain", "relaxed")


@dataclasses.dataclass(frozen=True)
class PlanOptions(CostWeights):
    """Options of ``planners.plan``.

    The cost weights (``w_*``, ``length_scale``) are the fields of ``planners.cost.CostWeights``
    (the task cost shared with iLQR and MPPI), described here with their defaults.

    horizon: number of steps N (each ``params.h`` s long).
    schedule: decreasing rho values (N m), one IPOPT round each, each warm-started from
        the last; the env's rho is appended when the schedule ends above it
        (default: the paper's fast schedule 1e-3 -> 1e-4).
    w_position: weight of the block position error, per (``length_scale`` m)^2, per step.
    w_angle: weight of the block angle error, per rad^2, per step.
    w_control: weight of the control effort, per (u / u_max)^2, per step.
    w_approach: weight of the pusher-block gap, per (``length_scale`` m)^2, per step
        (default 0: off).  The cost is ``planners.cost``'s, shared with iLQR and MPPI.
    w_terminal: multiplies the tracking weights at the last state (100: success needs the
        block within a few mm, where 10 left it short; MPC on the development tasks:
        box 9/10, push-T without rotation 9/10 (from 7/10), push-T 9/10 (from 7/10)).
    length_scale: m, the position error's unit in the cost.
    max_iter: IPOPT iteration cap of the first round; ``max_iter_later`` of the others.
    tol: IPOPT's tolerance (constraints are in m and rad).
    solver: ``ipopt`` (default) or ``fatrop`` (CasADi's structure-exploiting solver).
    sigma_bound: bound on |sigma| (keeps exp finite).
    complementarity: ``log_domain`` (default: one sigma per row, s = sqrt(rho) e^sigma and
        lambda = sqrt(rho) e^-sigma, complementarity by construction) or ``relaxed`` (the
        seed paper's Sec. III variant: a sigma for the gap and a sigma_lambda for the force,
        lambda = sqrt(rho) e^sigma_lambda, with ``sigma + sigma_lambda = 0`` imposed as an
        equality constraint; the plan's sigma is then (N, 2 n_rows), gap block first).
    initial_guess: ``rollout`` (heuristic push simulated by the env's step) or ``zeros``.
    final_rho: the last round's rho, N m (default None: the env's rho).  Set it to plan
        with one rho and execute in an env with another.
    smoothing: m, the contact geometry's smoothing length (``ModelParams.smoothing``) in
        every round but the last (0: exact).  Default 5 mm: on the exact geometry the
        last round converged in 4/10 push-T development tasks (line search stalls at
        face and corner switches); smoothed, in 10/10.
    final_smoothing: m, the last round's smoothing (None: the env's, so the plan is the
        env's own dynamics and replays exactly in it).  Default 0.5 mm: IPOPT converges
        (10/10 push-T development tasks, 9/10 box, 10/10 push-T without rotation; exact:
        4/10 push-T) and the gap differs from the exact one by about 0.01 mm at contact,
        so MPC executes it on the exact env.  0.1 mm failed (0/10) with NaN derivatives
        before an overflow in the geometry was fixed; it has not been measured since.
    solver_options: extra options for the solver (a dict, e.g. ``{"mu_strategy": "adaptive"}``
        for IPOPT), passed through.
    verbose: IPOPT's print level (0 = quiet).
    """

    horizon: int = 60
    schedule: Tuple[float, ...] = (1e-3, 1e-4)
    max_iter: int = 300
    max_iter_later: int = 200
    tol: float = 1e-8
    solver: str = "ipopt"
    sigma_bound: float = 30.0
    complementarity: str = "log_domain"
    initial_guess: str = "rollout"
    final_rho: Optional[float] = None
    smoothing: float = 0.005
    final_smoothing: Optional[float] = 0.0005
    solver_options: Tuple[Tuple[str, object], ...] = ()
    verbose: int = 0

    def __post_init__(self):
        if not isinstance(self.horizon, int) or isinstance(self.horizon, bool) or self.horizon < 1:
            raise ValueError(f"horizon must be an integer >= 1, got {self.horizon!r}")
        for name in ("max_iter", "max_iter_later"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        super().__post_init__()  # the cost weights
        for name in ("tol", "sigma_bound"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"unknown solver {self.solver!r}; choose one of {SOLVERS}")
        if self.complementarity not in COMPLEMENTARITY:
            raise ValueError(f"unknown complementarity {self.complementarity!r}; choose one of {COMPLEMENTARITY}")
        if self.initial_guess not in ("rollout", "zeros"):
            raise ValueError(f"unknown initial_guess {self.initial_guess!r}; choose 'rollout' or 'zeros'")
        if self.final_rho is not None and not (
            isinstance(self.final_rho, (int, float)) and math.isfinite(self.final_rho) and self.final_rho > 0
        ):
            raise ValueError(f"final_rho must be a finite number > 0 or None, got {self.final_rho!r}")
        for name in ("smoothing", "final_smoothing"):
            value = getattr(self, name)
            if not (value is None and name == "final_smoothing") and not (
                isinstance(value, (int, float)) and math.isfinite(value) and value >= 0
            ):
                raise ValueError(f"{name} must be a finite length >= 0 (m), got {value!r}")
        object.__setattr__(self, "schedule", check_schedule(self.schedule))
        extra = dict(self.solver_options)  # stored as sorted pairs, so options stay hashable
        object.__setattr__(self, "solver_options", tuple(sorted(extra.items())))

    def replace(self, **changes) -> "PlanOptions":
        """A copy with some options changed (validated again)."""
        return make_options(self, **changes)


def make_options(base: Optional[PlanOptions] = None, **changes) -> PlanOptions:
    """``base`` (defaults when None) with ``changes``; unknown names give a ValueError."""
    return updated(PlanOptions, base, "planner", **changes)


def updated(cls, base, what: str, **changes):
    """``base`` (the defaults of the dataclass ``cls`` when None) with ``changes``, validated
    again; unknown names give a ValueError naming them (``what``: whose options)."""
    base = base or cls()
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(changes) - known)
    if unknown:
        raise ValueError(f"unknown {what} option(s) {unknown}; known: {sorted(known)}")
    return dataclasses.replace(base, **changes)
