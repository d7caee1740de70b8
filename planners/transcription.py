"""Direct transcription of the planning problem as a CasADi NLP.

Decision variables, stage by stage: ``q_k`` (nq), ``u_k`` (2, m), ``sigma_k``
(n_rows) for k < N, then ``q_N``.  With ``complementarity="relaxed"`` (the seed
paper's Sec. III variant) each stage has two log-domain blocks instead, ``sigma_k``
for the gap (s = sqrt(rho) e^sigma) and ``sigma_lambda_k`` for the force (lambda =
sqrt(rho) e^sigma_lambda), tied by the equality rows ``sigma_k + sigma_lambda_k = 0``
(s lambda = rho); the paper's explicit ``lambda_k`` with its row ``lambda_k =
sqrt(rho) e^sigma_lambda_k`` is substituted.  Equality constraints per step: the env's
step residual ``kkt_residual`` (traced with ``casadi_ops``, so env and planner
share one model) with ``dq = q_{k+1} - q_k``; the force-balance rows are
scaled by 1/Q_ii so that every row is in m (or rad).  For fatrop, which needs
explicit dynamics, Q being diagonal gives ``dq`` from the force balance and the
constraints are ``q_{k+1} = q_k + dq`` and the gap rows.  Inequalities: the
commanded pusher position ``q_p + u`` stays in the workspace, as the env's
``command`` enforces.  Bounds: |u_i| <= u_max (the action bound), |sigma| <=
``sigma_bound``, ``q_0`` fixed to the start.  Parameters: rho (N m) and the goal
(x, y, theta), so one compiled problem serves every round and every task.
"""
from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import casadi as ca
import numpy as np

from logpush_env.dynamics import cost_terms, kkt_residual, to_origin
from logpush_env.ops import casadi_ops

from .cost import running_cost, terminal_cost
from .schedule import shift_sigma


class Layout(NamedTuple):
    """Sizes of the stage-wise decision vector."""

    nq: int
    n_rows: int
    horizon: int
    relaxed: bool = False  # two sigma blocks per stage (gap, force)

    @property
    def n_sigma(self) -> int:
        return 2 * self.n_rows if self.relaxed else self.n_rows

    @property
    def stage(self) -> int:
        return self.nq + 2 + self.n_sigma

    def full_sigma(self, sigma) -> np.ndarray:
        """sigma (N, n_rows) or (N, n_sigma) -> (N, n_sigma); a relaxed layout given one
        block starts its force block at sigma_lambda = -sigma."""
        sigma = np.asarray(sigma, float)
        if self.relaxed and sigma.shape[-1] == self.n_rows:
            return np.concatenate([sigma, -sigma], axis=-1)
        if sigma.shape[-1] != self.n_sigma:
            raise ValueError(f"sigma has {sigma.shape[-1]} columns; the layout has {self.n_sigma}")
        return sigma

    def shift(self, sigma, rho_prev: float, rho: float) -> np.ndarray:
        """``schedule.shift_sigma`` per block: the force block as -sigma_lambda."""
        sigma = self.full_sigma(sigma)
        if not self.relaxed:
            return shift_sigma(sigma, rho_prev, rho)
        gap, force = sigma[:, : self.n_rows], sigma[:, self.n_rows :]
        return np.concatenate([shift_sigma(gap, rho_prev, rho), -shift_sigma(-force, rho_prev, rho)], axis=1)

    @property
    def n_x(self) -> int:
        return self.horizon * self.stage + self.nq

    def pack(self, states, controls, sigma) -> np.ndarray:
        """(N+1, nq), (N, 2), (N, n_rows or n_sigma) -> decision vector."""
        stages = np.concatenate([states[:-1], controls, self.full_sigma(sigma)], axis=1)
        return np.concatenate([stages.ravel(), states[-1]])

    def unpack(self, x):
        """Decision vector -> states (N+1, nq), controls (N, 2) m, sigma (N, n_sigma)."""
        x = np.asarray(x, float).ravel()
        stages = x[: self.horizon * self.stage].reshape(self.horizon, self.stage)
        states = np.vstack([stages[:, : self.nq], x[None, -self.nq :]])
        return states, stages[:, self.nq : self.nq + 2], stages[:, self.nq + 2 :]


class Problem(NamedTuple):
    """A compiled NLP: the solver, its layout and the constant bounds."""

    solver: ca.Function
    layout: Layout
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray


def build(params, options, max_iter: int) -> Problem:
    """The NLP of ``options.horizon`` steps for the model ``params`` (its rho is ignored:
    rho is a parameter) with an iteration cap.  Cached on what shapes the problem."""
    shaping = options.replace(
        schedule=(1.0,), initial_guess="rollout", max_iter=max_iter, max_iter_later=1, final_rho=None, smoothing=0.0, final_smoothing=None
    )
    return _build(params.replace(rho=1.0), shaping)


@lru_cache(maxsize=32)
def _build(params, options) -> Problem:
    ops = casadi_ops()
    layout = Layout(params.nq, params.n_rows, options.horizon, options.complementarity == "relaxed")
    nq, nr, N = layout.nq, layout.n_rows, layout.horizon
    rho, goal = ca.SX.sym("rho"), ca.SX.sym("goal", 3)
    model = params.replace(rho=rho)
    x = ca.SX.sym("x", layout.n_x)
    stage = lambda k: x[k * layout.stage : (k + 1) * layout.stage]  # noqa: E731
    q_of = lambda k: x[N * layout.stage :] if k == N else stage(k)[:nq]  # noqa: E731

    bound = params.pusher_bound
    weights = options.weights
    rows, lbg, running = [], [], 0
    for k in range(N):
        s = stage(k)
        q, u, sigma = s[:nq], s[nq : nq + 2], s[nq + 2 :]
        q_next = q_of(k + 1)
        qs, us, sg = [q[i] for i in range(nq)], [u[0], u[1]], [sigma[j] for j in range(nr)]
        # kkt_residual's lambda is sqrt(rho) e^-sigma: the relaxed force block enters as -sigma_lambda
        sg_force = [-sigma[nr + j] for j in range(nr)] if layout.relaxed else sg
        q_diag, _ = cost_terms(params, us)
        if options.solver == "fatrop":  # explicit form x_{k+1} = f(x_k, u_k): dq from the force balance (Q diagonal)
            dz = [-r / d for r, d in zip(kkt_residual(ops, model, qs, us, [0.0] * nq, sg_force)[:nq], q_diag)]
            dq = to_origin(ops, model, qs, dz)
            res = kkt_residual(ops, model, qs, us, dq, sg)
            dynamics = [q_next[i] - qs[i] - dq[i] for i in range(nq)] + res[nq:]
        else:
            dq = [q_next[i] - qs[i] for i in range(nq)]
            res = kkt_residual(ops, model, qs, us, dq, sg)
            force = kkt_residual(ops, model, qs, us, dq, sg_force)[:nq] if layout.relaxed else res[:nq]
            dynamics = [force[i] / q_diag[i] for i in range(nq)] + res[nq:]
        if layout.relaxed:  # the relaxed complementarity s lambda = rho, in the log domain
            dynamics += [sigma[j] + sigma[nr + j] for j in range(nr)]
        rows += dynamics + [q[0] + u[0], q[1] + u[1]]  # step residual, then the commanded pusher position
        lbg += [0.0] * len(dynamics) + [-bound, -bound]
        running += running_cost(ops, params, weights, q_next, u, goal)
    f = running / N + terminal_cost(params, weights, q_of(N), goal)
    lbg = np.array(lbg)
    ubg = np.where(lbg == 0.0, 0.0, bound)

    big = np.inf
    stage_lb = np.concatenate([np.full(nq, -big), np.full(2, -params.u_max), np.full(layout.n_sigma, -options.sigma_bound)])
    lbx = np.concatenate([np.tile(stage_lb, N), np.full(nq, -big)])
    nlp = {"x": x, "p": ca.vertcat(rho, goal), "f": f, "g": ca.vertcat(*rows)}
    solver = ca.nlpsol("logpush_plan", options.solver, nlp, _solver_options(options, lbg == ubg))
    return Problem(solver, layout, lbx, -lbx, lbg, ubg)


def _solver_options(options, equality) -> dict:
    if options.solver == "fatrop":
        return {
            "structure_detection": "auto",
            "equality": [bool(e) for e in equality],
            "expand": True,
            "print_time": False,
            "fatrop": {"print_level": options.verbose, "tol": options.tol, "max_iter": options.max_iter, **dict(options.solver_options)},
        }
    return {
        "print_time": False,
        "ipopt": {
            "print_level": options.verbose,
            "sb": "yes",
            "tol": options.tol,
            "constr_viol_tol": options.tol,
            "max_iter": options.max_iter,
            "mu_strategy": "monotone",
            **dict(options.solver_options),
        },
    }
