"""One quasi-dynamic step with log-barrier-smoothed contact, in pure JAX.

The step solves   min_dq  1/2 dq' Q dq + b' dq - rho * sum_j log(phi_j + J_j dq)
with Q = diag(k_a, k_a, m/h^2, m/h^2[, I/h^2]) and b = -[k_a u; 0].  In the log
domain, s_j = sqrt(rho) exp(sigma_j) (gap, m) and lambda_j = sqrt(rho) exp(-sigma_j)
(force, N), so s * lambda = rho by construction, and the optimality conditions are

    r1 = Q dq + b - J' lambda = 0          (force balance, N)
    r2 = phi + J dq - s = 0                (linearised gap, m)

Q is diagonal, so r1 = 0 gives dq = Q^-1 (J' lambda - b) exactly and the solve is
Newton's method on sigma alone (Permenter 2022), with steps capped at one in the
max-norm, which needs no feasible start: it converged on all of 750,000 random
states (24-44% of them penetrating, rho from 1e-6 to 1e-2), in at most 32 iterations.
The walls' and obstacles' pairs (``geometry.world_contacts``) add rows after the pusher's;
with more than ``ROW_SPACE_ROWS`` rows, Newton's system is solved over the configuration
instead (the Woodbury identity: an nq x nq system however many rows, see ``_direction``).
Gradients of the answer use the implicit function theorem (``jax.lax.custom_root``).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .geometry import Pair, block_contacts, world_contacts
from .linalg import spd_solve
from .ops import JAX_OPS
from .params import ModelParams

SIGMA_MAX = 50.0  # |sigma| cap: keeps exp(2 sigma) finite in float64
DEFAULT_RTOL = 1e-9  # converged when |r2_j| <= RTOL * s_j + ATOL for every row: the gaps'
DEFAULT_ATOL = 1e-14  # m    and forces' relative error is RTOL, down to float64 round-off
DEFAULT_MAX_ITER = 60


def com_offset(ops, params: ModelParams, q):
    """The centre of mass relative to the block frame's origin, world frame (x, y), m:
    R(theta) (com_x, com_y)."""
    c, s = ops.cos(q[4]), ops.sin(q[4])
    return c * params.com_x - s * params.com_y, s * params.com_x + c * params.com_y


def to_com(ops, params: ModelParams, q, dq):
    """A change ``dq`` of (pusher, block origin, angle) as the change of (pusher, centre of
    mass, angle), linearised at ``q``: dx_com = dx + (-d_y, d_x) dtheta, d = ``com_offset``.
    The step's cost is diagonal in these coordinates (the block turns about its centre of mass)."""
    if not params.rotation:
        return list(dq)
    dx, dy = com_offset(ops, params, q)
    return [dq[0], dq[1], dq[2] - dy * dq[4], dq[3] + dx * dq[4], dq[4]]


def to_origin(ops, params: ModelParams, q, dz):
    """The inverse of ``to_com``: a change of (pusher, centre of mass, angle) as ``dq``."""
    if not params.rotation:
        return list(dz)
    dx, dy = com_offset(ops, params, q)
    return [dz[0], dz[1], dz[2] + dy * dz[4], dz[3] - dx * dz[4], dz[4]]


def constraint_rows(ops, params: ModelParams, q):
    """Gaps ``phi`` (m, one per row) and Jacobian rows ``J`` (nq each) of the pusher-block
    pairs at ``q``.

    Without friction each contact pair has one row, its normal.  With friction
    (Anitescu's relaxation, cone written by its two edges) a pair gives
    J_n + mu J_t and J_n - mu J_t, both with the pair's gap.  Lists of scalars,
    so that JAX and CasADi trace the same code.  The rows are in the coordinates of
    ``to_com`` (the angle's column takes the lever arm from the centre of mass).
    """
    return _rows(ops, params, q, _pusher_pairs(ops, params, q))


def all_rows(ops, params: ModelParams, q):
    """Every row of the step: those of ``constraint_rows``, then those of the contacts with
    the walls and obstacles (``geometry.world_contacts``), built alike (n_rows in all)."""
    return _rows(ops, params, q, _pusher_pairs(ops, params, q) + world_contacts(ops, params, q))


def _pusher_pairs(ops, params: ModelParams, q):
    """The pusher-block contacts (``geometry.block_contacts``) as pairs that move both bodies."""
    return [Pair(c, pusher=True, block=True) for c in block_contacts(ops, params, q)]


def _rows(ops, params: ModelParams, q, pairs):
    """Gaps and Jacobian rows of ``pairs`` (``geometry.Pair``): for a pair with normal n (from
    the block to the other body) and lever arm r (from the centre of mass), the normal row is
    [n, -n, -(r x n)] over (pusher, block, angle), with the columns of a body the pair does not
    move zero; with friction the cone's edges add +- mu times the same row of t = z x n."""
    phi, rows = [], []
    com = com_offset(ops, params, q) if params.rotation else (0.0, 0.0)
    for c, pusher, block in pairs:
        rx, ry = c.rx - com[0], c.ry - com[1]

        def row(vx, vy):
            out = ([vx, vy] if pusher else [0.0, 0.0]) + ([-vx, -vy] if block else [0.0, 0.0])
            if params.rotation:
                out.append(-(rx * vy - ry * vx) if block else 0.0)
            return out

        j_n = row(c.nx, c.ny)
        if not params.friction:
            phi.append(c.phi)
            rows.append(j_n)
            continue
        j_t = row(-c.ny, c.nx)  # t = z x n
        for sign in (1.0, -1.0):
            phi.append(c.phi)
            rows.append([a + sign * params.mu * t for a, t in zip(j_n, j_t)])
    return phi, rows


def cost_terms(params: ModelParams, u):
    """Diagonal of Q (N/m) and b (N) of the step's quadratic cost, as lists."""
    block = params.mass / params.h**2
    q_diag = [params.k_a, params.k_a, block, block]
    b = [-params.k_a * u[0], -params.k_a * u[1], 0.0 * u[0], 0.0 * u[0]]
    if params.rotation:
        q_diag.append(params.inertia / params.h**2)
        b.append(0.0 * u[0])
    return q_diag, b


def kkt_residual(ops, params: ModelParams, q, u, dq, sigma):
    """The step's optimality conditions as a list: force balance r1 (nq, N),
    then gaps r2 (n_rows, m).  ``q_next = q + dq``.  Used as the planner's
    dynamics constraints, so env and planner share one model."""
    dq = to_com(ops, params, q, dq)
    q_diag, b = cost_terms(params, u)
    phi, rows = all_rows(ops, params, q)
    root = ops.sqrt(params.rho)
    lam = [root * ops.exp(-sg) for sg in sigma]
    gap = [root * ops.exp(sg) for sg in sigma]
    r1 = [
        q_diag[i] * dq[i] + b[i] - sum(rows[j][i] * lam[j] for j in range(len(rows)))
        for i in range(len(q_diag))
    ]
    r2 = [phi[j] + sum(rows[j][i] * dq[i] for i in range(len(dq))) - gap[j] for j in range(len(rows))]
    return r1 + r2


def problem_data(params: ModelParams, q, u):
    """The smoothed convex problem of one step at ``q`` (nq,) with command ``u`` (2,), m, in
    the coordinates of ``to_com`` (the same as q's for a block whose centre of mass is its centroid).

    Returns ``(Q, b, phi, J)``: Q (nq, nq) N/m, b (nq,) N, phi (n_rows,) m, J (n_rows, nq).
    """
    q_diag, b = cost_terms(params, u)
    phi, rows = all_rows(JAX_OPS, params, [q[i] for i in range(params.nq)])
    return (
        jnp.diag(jnp.stack(jnp.broadcast_arrays(*q_diag))),
        jnp.stack(jnp.broadcast_arrays(*b)),
        jnp.stack(phi),
        jnp.stack([jnp.stack(r) for r in rows]),
    )


class StepResult(NamedTuple):
    """The answer of one step.  q_next, dq: (nq,), m and rad.  lam: forces per row, N.
    s: gaps per row, m.  sigma: log-domain variables (warm start for the next step).
    iterations; residual: max_j |r2_j|, m; converged: |r2_j| <= rtol s_j + atol for
    every row within the iteration cap, and the answer finite."""

    q_next: jax.Array
    dq: jax.Array
    lam: jax.Array
    s: jax.Array
    sigma: jax.Array
    iterations: jax.Array
    residual: jax.Array
    converged: jax.Array


class _Reduced(NamedTuple):
    """The step as Newton's method on sigma alone: r2(sigma) (``gap_residual``), the map
    sigma -> dq, the diagonal of M = J Q^-1 J' (n_rows,), what Newton's linear system is built
    from (``_direction``) and sqrt(rho)."""

    gap_residual: object
    dq_of: object
    m_diag: jax.Array
    parts: tuple
    root: jax.Array


ROW_SPACE_ROWS = 8  # the most rows solved over the rows: at 4,096 copies faster with 6, slower with 12


def _row_space(params: ModelParams) -> bool:
    """Whether Newton's system is solved over the rows (every preset without walls, and up to
    ``ROW_SPACE_ROWS``) rather than over the configuration (nq x nq, however many rows)."""
    return params.n_rows <= max(params.nq, ROW_SPACE_ROWS)


def _reduced(params, q, u) -> _Reduced:
    """r2(sigma) = c + M lambda(sigma) - s(sigma), with M = J Q^-1 J' and c = phi - J Q^-1 b
    (M formed only when Newton's system is solved over the rows); also the map sigma -> dq."""
    Q, b, phi, J = problem_data(params, q, u)
    q_inv = 1.0 / jnp.diag(Q)
    JQ = J * q_inv
    c = phi - JQ @ b
    root = jnp.sqrt(params.rho)

    def dq_of(sigma):
        dz = q_inv * (J.T @ (root * jnp.exp(-sigma)) - b)
        return jnp.stack(to_origin(JAX_OPS, params, q, [dz[i] for i in range(params.nq)]))

    if _row_space(params):
        M = JQ @ J.T

        def gap_residual(sigma):
            return c + jnp.sum(M * (root * jnp.exp(-sigma)), axis=1) - root * jnp.exp(sigma)

        return _Reduced(gap_residual, dq_of, jnp.diag(M), (M,), root)

    def gap_residual(sigma):
        return c + JQ @ (J.T @ (root * jnp.exp(-sigma))) - root * jnp.exp(sigma)

    return _Reduced(gap_residual, dq_of, jnp.sum(JQ * J, axis=1), (jnp.diag(Q), J), root)


def _direction(params, parts, lam, s, r2):
    """Newton's step in sigma, (M Lambda + S) d = r2, from ``_Reduced.parts``: over the rows in
    the symmetric form (M + diag(s / lam)) y = r2, d = y / lam; over the configuration with the
    normal matrix (Q + J' diag(lam / s) J) v = J' diag(lam / s) r2, d = (r2 - J v) / s."""
    if _row_space(params):
        (M,) = parts
        return spd_solve(M + jnp.diag(s / lam), r2) / lam
    q_diag, J = parts
    w = lam / s
    v = spd_solve(jnp.diag(q_diag) + (J.T * w) @ J, J.T @ (w * r2))
    return (r2 - J @ v) / s


def _predict(reduced: _Reduced, sigma):
    """Warm start: rows whose gap hardly depends on their own force (open contacts)
    take the gap they would have if all forces stayed as in ``sigma``; others keep it."""
    root = reduced.root
    lam, s = root * jnp.exp(-sigma), root * jnp.exp(sigma)
    s_fixed = reduced.gap_residual(sigma) + s  # c + M lambda
    open_row = (reduced.m_diag * lam < s) & (s_fixed > 0.5 * s)
    predicted = jnp.log(jnp.where(open_row, s_fixed, s) / root)
    return jnp.clip(predicted, -SIGMA_MAX, SIGMA_MAX)


def _newton(params, gap_residual, parts, root, sigma0, rtol, atol, max_iter):
    """Damped Newton on sigma: (M Lambda + S) d = r2 (``_direction``), step scaled to max |d| <= 1."""

    def body(state):
        sigma, it, _ = state
        r2 = gap_residual(sigma)
        lam, s = root * jnp.exp(-sigma), root * jnp.exp(sigma)
        d = _direction(params, parts, lam, s, r2)
        alpha = jnp.minimum(1.0, 1.0 / jnp.maximum(jnp.max(jnp.abs(d)), 1e-300))
        sigma = jnp.clip(sigma + alpha * d, -SIGMA_MAX, SIGMA_MAX)
        return sigma, it + 1, excess(sigma)

    def cond(state):
        _, it, res = state
        return (it < max_iter) & (res > 1.0)

    def excess(sigma):  # <= 1 when converged
        return jnp.max(jnp.abs(gap_residual(sigma)) / (rtol * root * jnp.exp(sigma) + atol))

    init = (sigma0, jnp.asarray(0, jnp.int32), excess(sigma0))
    sigma, it, _ = jax.lax.while_loop(cond, body, init)
    return sigma, it.astype(sigma.dtype)  # float aux: custom_root wants float tangents


def step(
    params: ModelParams, q, u, sigma0=None, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL, max_iter=DEFAULT_MAX_ITER
) -> StepResult:
    """One step from ``q`` (nq,) with commanded pusher displacement ``u`` (2,), m.

    ``sigma0`` (n_rows,) warm-starts the solve (zeros by default).  Pure: jit it,
    vmap it over ``q``, ``u`` and ``params``; differentiate ``q_next`` with respect
    to ``q``, ``u`` and ``params.rho`` (implicit function theorem, not unrolling).
    """
    q = jnp.asarray(q, jnp.float64)
    u = jnp.asarray(u, jnp.float64)
    if sigma0 is None:
        sigma0 = jnp.zeros(params.n_rows, jnp.float64)
    reduced = _reduced(params, q, u)
    gap_residual, dq_of, root = reduced.gap_residual, reduced.dq_of, reduced.root
    sigma0 = _predict(reduced, jax.lax.stop_gradient(sigma0))
    parts = tuple(jax.lax.stop_gradient(p) for p in reduced.parts)

    def solve(f, x0):
        return _newton(params, f, parts, jax.lax.stop_gradient(root), x0, rtol, atol, max_iter)

    def tangent_solve(g, y):
        return jnp.linalg.solve(jax.jacobian(g)(y), y)

    sigma, iterations = jax.lax.custom_root(
        gap_residual, jax.lax.stop_gradient(sigma0), solve, tangent_solve, has_aux=True
    )
    dq = dq_of(sigma)
    q_next = q + dq
    finite = jnp.all(jnp.isfinite(q_next))
    gaps = root * jnp.exp(sigma)
    r2 = jnp.abs(gap_residual(sigma))
    return StepResult(
        q_next=jnp.where(finite, q_next, q),
        dq=jnp.where(finite, dq, 0.0),
        lam=root * jnp.exp(-sigma),
        s=gaps,
        sigma=sigma,
        iterations=iterations.astype(jnp.int32),
        residual=jnp.max(r2),
        converged=jnp.all(r2 <= rtol * gaps + atol) & finite,
    )
