"""iLQR on the differentiable step, with control limits and rho continuation.

Shooting: the plan is the control sequence u_0..u_{N-1} (m); the states are the
env's own step (``dynamics.step`` after ``functional.command``, so the commanded
pusher stays in the workspace) rolled out from the start.  Each iteration:

1. roll out at this iteration's rho and linearise: A_k = d q_{k+1}/d q_k, B_k =
   d q_{k+1}/d u_k by ``jax.jacfwd`` of the step (implicit-function derivatives);
   the cost's exact derivatives (``planners.cost``), no second derivatives of the
   dynamics (Gauss-Newton);
2. backward pass with control limits (Tassa, Mansard, Todorov, ICRA 2014): each
   stage's feedforward k_k solves the box QP  min 1/2 d' Quu d + Qu' d  over
   lo <= u_k + d <= hi  (exactly: two controls have nine active sets; Tassa et al.
   use projected Newton for the general case); the feedback gain acts on the free
   controls only; Quu is regularised by mu I (Levenberg);
3. forward pass for a few step sizes alpha at once (vmapped), controls clipped to
   the limits; the best one is taken if it lowers the cost (mu shrinks),
   otherwise the plan stays and mu grows.

The rho of each iteration comes from an array (continuation: the early
iterations on larger rho, the last ones on the final rho), so one compiled
function serves every task and schedule of the same length; ``solve`` is vmapped
over a batch of tasks.
"""
from __future__ import annotations

import dataclasses
import time
from functools import lru_cache
from typing import NamedTuple, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from logpush_env.functional import command, substepped
from logpush_env.linalg import spd_solve
from logpush_env.ops import JAX_OPS

from .controller import Plan, RecedingHorizonController
from .checks import check_int, check_number
from .cost import CostWeights, control_cost, state_cost, terminal_cost, trajectory_cost
from .initial_guess import heuristic_controls
from .options import updated
from .plan import task_goal
from .schedule import check_schedule, rounds

ALPHAS = (1.0, 0.5, 0.25, 0.1, 0.03, 0.01)  # forward-pass step sizes, tried at once
MU_MIN, MU_MAX, MU_UP, MU_DOWN = 1e-8, 1e4, 10.0, 0.3
GUESSES = ("heuristic", "zeros")  # the controller's fresh initial guess


@dataclasses.dataclass(frozen=True)
class ILQROptions(CostWeights):
    """Options of ``planners.ilqr.solve`` (and ``ILQRController``).

    horizon: steps N.  schedule: decreasing rho values (N m) of the continuation; the
    final rho (``final_rho``, default the env's) is appended as the last round.
    iterations: iLQR iterations per round before the last; final_iterations: of the
    last round (5 and 10: with MPC re-planning every 10 steps, 8/8 push-T test tasks at a
    median 0.94 s of planning per episode; 10 and 20 re-planning every 5 steps: 8/8 at
    4.6 s).  mu0: initial Levenberg regularisation added to Quu (cost units per m^2 of
    control; the control term alone contributes 2 w_control / (N u_max^2)).  smoothing:
    m, the model geometry's smoothing (None: the env's).  The cost weights as in
    ``CostWeights`` (default: the IPOPT planner's, plus a small approach term that pulls
    the pusher to the block where the barrier's force at a distance is too weak to).
    """

    horizon: int = 40
    schedule: Tuple[float, ...] = (1e-3, 1e-4)
    iterations: int = 5
    final_iterations: int = 10
    final_rho: Optional[float] = None
    mu0: float = 1e-3
    smoothing: Optional[float] = None
    w_approach: float = 1.0  # the cost weights are CostWeights' fields; this default differs

    def __post_init__(self):
        check_int("horizon", self.horizon)
        check_int("iterations", self.iterations, 0)
        check_int("final_iterations", self.final_iterations)
        object.__setattr__(self, "schedule", check_schedule(self.schedule))
        check_number("mu0", self.mu0)
        check_number("final_rho", self.final_rho, allow_none=True)
        check_number("smoothing", self.smoothing, strict=False, allow_none=True)
        super().__post_init__()  # the weights

    def replace(self, **changes) -> "ILQROptions":
        """A copy with some options changed (validated again)."""
        return updated(ILQROptions, self, "iLQR", **changes)


# --- the model -----------------------------------------------------------------------
def dynamics(params, q, u, sigma):
    """(q_next, sigma_next) of the env's step from ``q`` with control ``u`` (2,), m
    (clipped to |u_i| <= u_max and to the workspace like the env's action; its substeps)."""
    q_next, sigma_next = substepped(params, q, command(params, q, u / params.u_max), sigma)[:2]
    return q_next, sigma_next


def rollout(params, q0, controls, sigma0):
    """States (N+1, nq) and the solver's sigma before each step (N, n_rows)."""

    def body(carry, u):
        q, sigma = carry
        q_next, sigma_next = dynamics(params, q, u, sigma)
        return (q_next, sigma_next), (q_next, sigma)

    _, (states, sigmas) = jax.lax.scan(body, (q0, sigma0), controls)
    return jnp.vstack([q0[None], states]), sigmas


def control_bounds(params, q):
    """Bounds (lo, hi), each (2,) m, on the control at ``q``: the action bound and the workspace."""
    bound = params.pusher_bound
    return jnp.maximum(-params.u_max, -bound - q[:2]), jnp.minimum(params.u_max, bound - q[:2])


# --- the backward pass -----------------------------------------------------------------
def box_qp(H, g, lo, hi):
    """min 1/2 x' H x + g' x over lo <= x <= hi for two controls (H (2, 2) positive
    definite), exactly: the minimiser is the best feasible one of the nine active sets
    (each control free, at its lower or at its upper bound).  Returns x (2,) and the mask
    of its free (unclamped) components."""
    candidates, free = [jnp.linalg.solve(H, -g)], [jnp.array([True, True])]
    for i, j in ((0, 1), (1, 0)):  # x_i free, x_j at a bound
        for bound in (lo[j], hi[j]):
            x = jnp.zeros(2).at[j].set(bound).at[i].set(-(g[i] + H[i, j] * bound) / H[i, i])
            candidates.append(x)
            free.append(jnp.arange(2) == i)
    for a in (lo[0], hi[0]):
        for b in (lo[1], hi[1]):
            candidates.append(jnp.stack([a, b]))
            free.append(jnp.array([False, False]))
    x, free = jnp.stack(candidates), jnp.stack(free)
    feasible = jnp.all((x >= lo - 1e-12) & (x <= hi + 1e-12), axis=1)
    values = jnp.where(feasible, 0.5 * jnp.einsum("ni,ij,nj->n", x, H, x) + x @ g, jnp.inf)
    best = jnp.argmin(values)
    return jnp.clip(x[best], lo, hi), free[best]


def backward(A, B, lx, lu, lxx, luu, lo, hi, mu):
    """Gains k (N, 2) m and K (N, 2, nq) of the control-limited backward pass.
    A (N, nq, nq), B (N, nq, 2): the step's Jacobians; lx (N, nq), lxx (N, nq, nq): the
    cost's derivatives at q_1..q_N (q_0 is fixed); lu (N, 2), luu (N, 2, 2): at the
    controls; lo, hi (N, 2): the bounds on the change of each control."""
    nq = A.shape[-1]

    def body(carry, stage):
        Vx, Vxx = carry
        A_k, B_k, lx_k, lu_k, lxx_k, luu_k, lo_k, hi_k = stage
        Qx = lx_k + A_k.T @ Vx
        Qu = lu_k + B_k.T @ Vx
        Qxx = lxx_k + A_k.T @ Vxx @ A_k
        Quu = luu_k + B_k.T @ Vxx @ B_k
        Qux = B_k.T @ Vxx @ A_k
        H = Quu + mu * jnp.eye(2)
        k, free = box_qp(H, Qu, lo_k, hi_k)
        Hf = jnp.where(jnp.outer(free, free), H, jnp.eye(2))
        K = -jnp.stack([spd_solve(Hf, Qux[:, j]) for j in range(nq)], axis=1) * free[:, None]
        Vx = Qx + K.T @ Quu @ k + K.T @ Qu + Qux.T @ k
        Vxx = Qxx + K.T @ Quu @ K + K.T @ Qux + Qux.T @ K
        return (Vx, 0.5 * (Vxx + Vxx.T)), (k, K)

    init = (lx[-1], lxx[-1])  # the value at q_N
    stage_lx = jnp.vstack([jnp.zeros((1, nq)), lx[:-1]])  # stage k: the cost at q_k
    stage_lxx = jnp.concatenate([jnp.zeros((1, nq, nq)), lxx[:-1]])
    stages = (A, B, stage_lx, lu, stage_lxx, luu, lo, hi)
    _, (k, K) = jax.lax.scan(body, init, stages, reverse=True)
    return k, K


# --- one task -------------------------------------------------------------------------
def guide_cost(params, w_guide, controls, reference):
    """The guide term: w_guide |u_k - r_k|^2 / u_max^2, averaged over the steps (controls
    and reference (N, 2) m); it keeps a plan near a reference (a policy's own controls:
    guided policy search, Levine and Koltun 2013; PLATO, Kahn et al. 2017)."""
    d = controls - reference
    return w_guide * jnp.mean(jnp.sum(d * d, axis=-1)) / params.u_max**2


def _stage_costs(params, weights, goal, n, w_guide):
    """The cost's stage functions: of a state q_k (k >= 1; ``last``: k = N, the terminal
    term added) and of a control u_k with its reference r_k (the guide term), the 1/N included."""

    def state(q, last):
        return state_cost(JAX_OPS, params, weights, q, goal) / n + jnp.where(last, terminal_cost(params, weights, q, goal), 0.0)

    def control(u, r):
        return (control_cost(params, weights, u) + guide_cost(params, w_guide, u[None], r[None])) / n

    return state, control


class Solution(NamedTuple):
    """controls (N, 2) m; states (N+1, nq); cost at the final rho (with the guide term); costs (n_iter + 1,): the
    cost after each iteration (at that iteration's rho; first: the initial guess at the
    first rho); accepted (n_iter,) whether each iteration's step was taken."""

    controls: jax.Array
    states: jax.Array
    cost: jax.Array
    costs: jax.Array
    accepted: jax.Array


def solve_one(params, weights, q0, goal, controls, rhos, mu0, reference, w_guide):
    """iLQR for one task: start q0 (nq,), goal (3,), initial controls (N, 2) m, one rho per
    iteration (n_iter,), the guide term's reference (N, 2) m and weight (0: none).
    Returns a ``Solution``."""
    n = controls.shape[0]
    sigma0 = jnp.zeros(params.n_rows)
    alphas = jnp.asarray(ALPHAS)
    state_fn, control_fn = _stage_costs(params, weights, goal, n, w_guide)
    last = jnp.arange(1, n + 1) == n

    def cost_of(p, states, us):
        return trajectory_cost(p, weights, states, us, goal) + guide_cost(p, w_guide, us, reference)

    def forward(p, states, us, k, K, alpha):
        def body(carry, stage):
            q, sigma = carry
            q_ref, u_ref, k_k, K_k = stage
            lo, hi = control_bounds(p, q)
            u = jnp.clip(u_ref + alpha * k_k + K_k @ (q - q_ref), lo, hi)
            q_next, sigma_next = dynamics(p, q, u, sigma)
            return (q_next, sigma_next), (q_next, u)

        _, (qs, new_us) = jax.lax.scan(body, (q0, sigma0), (states[:-1], us, k, K))
        new_states = jnp.vstack([q0[None], qs])
        return new_states, new_us, cost_of(p, new_states, new_us)

    def iteration(carry, rho):
        us, mu = carry
        p = params.replace(rho=rho)
        states, sigmas = rollout(p, q0, us, sigma0)
        cost = cost_of(p, states, us)
        jac = jax.vmap(jax.jacfwd(lambda q, u, s: dynamics(p, q, u, s)[0], argnums=(0, 1)))
        A, B = jac(states[:-1], us, sigmas)
        x1 = states[1:]
        lx = jax.vmap(jax.grad(state_fn))(x1, last)
        lxx = jax.vmap(jax.hessian(state_fn))(x1, last)
        lu = jax.vmap(jax.grad(control_fn))(us, reference)
        luu = jax.vmap(jax.hessian(control_fn))(us, reference)
        lo, hi = jax.vmap(lambda q: control_bounds(p, q))(states[:-1])
        lo, hi = lo - us, hi - us
        k, K = backward(A, B, lx, lu, lxx, luu, lo, hi, mu)
        _, trial_us, trial_costs = jax.vmap(lambda a: forward(p, states, us, k, K, a))(alphas)
        trial_costs = jnp.where(jnp.isfinite(trial_costs), trial_costs, jnp.inf)
        best = jnp.argmin(trial_costs)
        accept = trial_costs[best] < cost
        us = jnp.where(accept, trial_us[best], us)
        mu = jnp.where(accept, jnp.maximum(mu * MU_DOWN, MU_MIN), jnp.minimum(mu * MU_UP, MU_MAX))
        return (us, mu), (jnp.where(accept, trial_costs[best], cost), accept)

    first_cost = cost_of(params.replace(rho=rhos[0]), rollout(params.replace(rho=rhos[0]), q0, controls, sigma0)[0], controls)
    (us, _), (costs, accepted) = jax.lax.scan(iteration, (controls, jnp.asarray(mu0, jnp.float64)), rhos)
    p = params.replace(rho=rhos[-1])
    states, _ = rollout(p, q0, us, sigma0)
    return Solution(us, states, cost_of(p, states, us), jnp.concatenate([first_cost[None], costs]), accepted)


@lru_cache(maxsize=16)
def compiled(weights: CostWeights):
    """``solve_one`` vmapped over tasks (q0, goal, controls) and jitted; params and the
    rho array are arguments, so one compile serves a shape."""
    batched = jax.vmap(lambda p, q0, goal, us, rhos, mu0, ref, w: solve_one(p, weights, q0, goal, us, rhos, mu0, ref, w),
                       in_axes=(None, 0, 0, 0, None, None, 0, None))
    return jax.jit(batched)


def iteration_rhos(options: ILQROptions, final_rho: float) -> np.ndarray:
    """The rho of each iteration: ``options.iterations`` per schedule round above the
    final rho, then ``options.final_iterations`` at it."""
    values = rounds(options.schedule, final_rho)
    counts = [options.iterations] * (len(values) - 1) + [options.final_iterations]
    return np.repeat(np.asarray(values, float), counts)


class ILQRResult(NamedTuple):
    """A batch of plans: actions (B, N, 2) in env units; controls (B, N, 2) m; states
    (B, N+1, nq); cost (B,) at the final rho (the guide term included); costs (B, n_iter + 1); accepted (B, n_iter);
    wall_time_s of the call (compile excluded after the first call of a shape)."""

    actions: np.ndarray
    controls: np.ndarray
    states: np.ndarray
    cost: np.ndarray
    costs: np.ndarray
    accepted: np.ndarray
    wall_time_s: float


def solve(params, starts, goals, controls, options: ILQROptions, final_rho: Optional[float] = None,
          reference=None, w_guide: float = 0.0) -> ILQRResult:
    """Plan a batch: starts (B, nq), goals (B, 3) (angles: the copies nearest the starts),
    initial controls (B, N, 2) m, on ``params`` (geometry smoothing: ``options.smoothing``)
    with the continuation down to ``final_rho`` (default ``options.final_rho``, else
    ``params.rho``); ``w_guide`` > 0 adds the guide term (``guide_cost``) towards
    ``reference`` (B, N, 2) m."""
    starts, goals, controls = (jnp.asarray(a, jnp.float64) for a in (starts, goals, controls))
    batch = starts.shape[0]
    if starts.shape != (batch, params.nq) or goals.shape != (batch, 3) or controls.shape != (batch, options.horizon, 2):
        raise ValueError(
            f"shapes {starts.shape}, {goals.shape}, {controls.shape}; expected ({batch}, {params.nq}), ({batch}, 3), "
            f"({batch}, {options.horizon}, 2)"
        )
    check_number("w_guide", w_guide, strict=False)
    reference = jnp.zeros_like(controls) if reference is None else jnp.asarray(reference, jnp.float64)
    if reference.shape != controls.shape:
        raise ValueError(f"reference must have the controls' shape {controls.shape}, got {reference.shape}")
    if options.smoothing is not None:
        params = params.replace(smoothing=options.smoothing)
    final = float(final_rho or options.final_rho or params.rho)
    rhos = jnp.asarray(iteration_rhos(options, final))
    tic = time.perf_counter()
    out = compiled(options.weights)(params, starts, goals, controls, rhos, float(options.mu0), reference, w_guide)
    out = jax.tree_util.tree_map(np.asarray, out)
    us = out.controls
    return ILQRResult(us / params.u_max, us, out.states, out.cost, out.costs, out.accepted, time.perf_counter() - tic)


class ILQRController(RecedingHorizonController):
    """Receding-horizon iLQR: every ``replan_every`` steps it plans ``options.horizon``
    steps from the env's state, in one batched call from two starts: the last plan
    shifted by the steps taken (zero controls appended) and, with ``fresh`` (default),
    the heuristic push (``initial_guess``; with ``guess="zeros"``, zero controls); the
    first plan starts from the heuristic and from zero controls.  Both run the full rho
    continuation down to the final rho (``final_rho``, default the env's), and it keeps
    the plan of lower cost.  Without ``fresh``, one start (the heuristic, then the
    shifted plan).  ``options``: an ``ILQROptions`` and/or its fields as keywords."""

    def __init__(self, env, replan_every: int = 10, fresh: bool = True, guess: str = "heuristic",
                 options: Optional[ILQROptions] = None, **changes):
        if not isinstance(fresh, bool):
            raise ValueError(f"fresh must be True or False, got {fresh!r}")
        if guess not in GUESSES:
            raise ValueError(f"unknown guess {guess!r}; choose one of {GUESSES}")
        self.fresh, self.guess = fresh, guess
        self.options = updated(ILQROptions, options, "iLQR", **changes)
        super().__init__(env, replan_every)

    def _replan(self) -> Plan:
        base = self.env.unwrapped
        q = base.q
        tail = None if self._plan is None else self._plan.controls[self._index :]
        return receding_plan(base.params, q, task_goal(self.env, q), tail, self.options,
                             self.options.final_rho or base.rho, self.fresh, self.guess)


def receding_plan(params, q, goal, tail, options: ILQROptions, final_rho: float, fresh: bool = True,
                  guess: str = "heuristic") -> Plan:
    """One plan of the receding-horizon iLQR (``ILQRController``) from ``q`` (nq,) to ``goal``
    (3,), in one batched call: from ``tail`` (the last plan's controls not yet played, (k, 2)
    m, zeros appended; None at an episode's first plan) and, with ``fresh``, from the fresh
    guess (the heuristic push, or zeros with ``guess="zeros"``); the first plan starts from the
    fresh guess and from zero controls.  The cheaper plan, at ``final_rho``."""
    horizon = options.horizon
    zeros = np.zeros((horizon, 2))
    first = heuristic_controls(params, q, goal, horizon) if guess == "heuristic" else zeros
    starts = [first, zeros] if tail is None else [np.vstack([tail, zeros[len(tail) :]]), first]
    starts = starts if fresh else starts[:1]  # the same batch size every call: one compile
    result = solve(params, np.repeat(q[None], len(starts), 0), np.repeat(np.asarray(goal)[None], len(starts), 0),
                   np.array(starts), options, final_rho=final_rho)
    best = int(np.argmin(result.cost))
    return Plan(result.actions[best], result.controls[best], float(result.cost[best]), result.wall_time_s)
