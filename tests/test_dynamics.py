"""The step against physics: complementarity, signs, cone, symmetry, balance, gradients,
and an independent convex solver."""
import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from logpush_env.dynamics import problem_data, step, to_com
from logpush_env.ops import JAX_OPS
from logpush_env.functional import min_gap
from logpush_env.params import preset
from logpush_env.scripted import push_start, straight_push

RHOS = (1e-2, 1e-3, 1e-4, 1e-5)
PENETRATION_TOL = 1e-4  # m, documented in the README: deepest penetration at rho = 1e-5


def contact_start(params, offset=0.0, standoff=0.005):
    return push_start(params, 0.0 if params.rotation else params.fixed_angle, offset, standoff=standoff)


def test_complementarity_and_gap_consistency(params, jit_step):
    """s * lambda = rho, s is the linearised gap phi + J dq, forces and gaps positive."""
    q = contact_start(params)
    u = np.array([0.0, params.u_max])
    r = jit_step(params, q, u)
    Q, b, phi, J = _PROBLEM_DATA(params, q, u)
    assert bool(r.converged)
    np.testing.assert_allclose(np.asarray(r.s * r.lam), params.rho, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(phi + J @ _IN_COM(params, q, r.dq)), np.asarray(r.s), atol=1e-9)
    assert np.all(np.asarray(r.lam) > 0) and np.all(np.asarray(r.s) > 0)


def test_force_balance(params, jit_step):
    """Q dq + b = J' lambda: the pusher's spring force and the block's inertia term are
    balanced by the contact forces, which act equally and oppositely on both bodies."""
    q = contact_start(params)
    u = np.array([0.01, params.u_max])
    r = jit_step(params, q, u)
    Q, b, _, J = _PROBLEM_DATA(params, q, u)
    dz = np.asarray(_IN_COM(params, q, r.dq))  # problem_data's coordinates
    np.testing.assert_allclose(Q @ dz + b, np.asarray(J.T @ r.lam), atol=1e-9)
    pusher_force = params.k_a * (np.asarray(u) - np.asarray(r.dq[:2]))  # applied by the spring, N
    block_force = params.mass / params.h**2 * dz[2:4]  # the centre of mass's
    np.testing.assert_allclose(pusher_force, block_force, atol=1e-8)  # action = reaction


def test_friction_stays_in_the_cone(jit_step):
    params = preset("pusht")
    rng = np.random.default_rng(3)
    for offset in rng.uniform(-0.09, 0.09, 10):
        q = contact_start(params, offset)
        u = rng.uniform(-1, 1, 2) * params.u_max
        u[1] = abs(u[1])
        r = jit_step(params, q, u)
        lam = np.asarray(r.lam).reshape(params.n_pairs, 2)
        normal = lam.sum(axis=1)
        tangential = params.mu * (lam[:, 0] - lam[:, 1])
        assert np.all(normal > 0)
        assert np.all(np.abs(tangential) <= params.mu * normal * (1 + 1e-12))


def test_no_contact_block_barely_moves(params, jit_step):
    """Far from contact only the barrier's force at a distance acts: about rho / phi."""
    q = contact_start(params, standoff=0.2)
    u = np.array([params.u_max, 0.0])
    r = jit_step(params, q, u)
    gap = float(_MIN_GAP(params, jnp.asarray(q)))
    assert gap > 0.19
    block_step = float(np.linalg.norm(np.asarray(r.dq[2:4])))
    bound = params.n_rows * params.rho / (gap - params.u_max) * params.h**2 / params.mass
    assert block_step <= bound
    np.testing.assert_allclose(np.asarray(r.dq[:2]), u, atol=bound * params.mass / params.h**2 / params.k_a * 2)


@pytest.mark.parametrize("name", ["box", "pusht_norot", "pusht"])
def test_gap_at_contact_shrinks_with_rho_and_never_penetrates(name):
    gaps, deepest = [], []
    for rho in RHOS:
        run = straight_push(preset(name, rho=rho), steps=30)
        assert run.converged.all()
        gaps.append(run.min_gaps[-1])  # in steady contact
        deepest.append(-run.min_gaps.min())
    assert all(a > b for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] < 1e-4
    assert max(deepest) < PENETRATION_TOL


def test_centred_push_translates_without_turning():
    params = preset("pusht")
    run = straight_push(params, steps=30)
    end = run.states[-1]
    assert end[3] - run.states[0][3] > 0.1  # pushed up
    assert abs(end[4]) < 1e-9 and abs(end[2]) < 1e-9  # no turn, no drift sideways


def test_off_centre_push_turns_the_right_way_and_mirrors():
    params = preset("pusht")
    right = straight_push(params, steps=20, offset=0.02).states[-1]
    left = straight_push(params, steps=20, offset=-0.02).states[-1]
    assert right[4] > 0.05  # pushing right of the centre turns counterclockwise
    np.testing.assert_allclose(left * [-1, 1, -1, 1, -1], right, atol=1e-8)  # mirror symmetry


def test_block_turns_about_its_centre_of_mass(jit_step):
    """Frictionless push on the stem's side face: a push whose line of action passes through
    the centre of mass translates the block without turning it; with the centre of mass at
    the area centroid the same push turns it (counterclockwise: +x below the centroid).
    At a small rho, so that the bar's force at a distance (it is 2 cm away) is negligible."""
    height = -0.03  # m, block frame: on the stem (the centroid is at 0)
    frictionless = preset("pusht").replace(friction=False, mu=0.0, rho=1e-7)
    pusher = [-0.025 - frictionless.pusher_radius - 0.001, height]
    q = np.array(pusher + [0.0, 0.0, 0.0])
    u = np.array([frictionless.u_max, 0.0])
    offset = jit_step(frictionless.replace(com_y=height), q, u)
    centred = jit_step(frictionless, q, u)
    assert bool(offset.converged) and bool(centred.converged)
    assert float(offset.dq[2]) > 0.005  # pushed along +x
    assert abs(float(offset.dq[4])) < 1e-3 * abs(float(centred.dq[4]))
    assert float(centred.dq[4]) > 1e-3
    # the centre of mass moves along the line of action: its x moves, its y stays
    com_before = np.array([0.0, height])
    turn = float(offset.dq[4])
    R = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    com_after = np.asarray(offset.q_next[2:4]) + R @ com_before
    assert abs(com_after[1] - height) < 1e-6


def test_step_is_invariant_under_translation_and_rotation(jit_step):
    params = preset("pusht")
    q = contact_start(params, 0.03)
    u = np.array([0.004, 0.015])
    base = np.asarray(jit_step(params, q, u).dq)
    shifted = q + np.array([0.1, -0.05, 0.1, -0.05, 0.0])
    np.testing.assert_allclose(np.asarray(jit_step(params, shifted, u).dq), base, atol=1e-9)
    a = 0.7
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    turned = np.concatenate([R @ q[:2], R @ q[2:4], [q[4] + a]])
    dq = np.asarray(jit_step(params, turned, R @ u).dq)
    np.testing.assert_allclose(dq, np.concatenate([R @ base[:2], R @ base[2:4], [base[4]]]), atol=1e-9)


def test_recovers_from_penetration(params, jit_step):
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = contact_start(params)
        box = params.boxes[rng.integers(len(params.boxes))]
        local = np.array(box[:2]) + rng.uniform(-1, 1, 2) * np.array(box[2:])
        angle = q[4] if params.rotation else params.fixed_angle
        c, s = math.cos(angle), math.sin(angle)
        q[:2] = q[2:4] + np.array([[c, -s], [s, c]]) @ local  # pusher centre inside the block
        sigma = None
        for _ in range(3):
            r = jit_step(params, q, np.zeros(2), sigma)
            assert bool(r.converged)
            q, sigma = np.asarray(r.q_next), r.sigma
        assert float(_MIN_GAP(params, jnp.asarray(q))) > -1e-3


def in_com_coordinates(params, q, dq):
    """``dq`` in the coordinates of ``problem_data`` (pusher, centre of mass, angle): ``to_com``."""
    return jnp.stack(to_com(JAX_OPS, params, q, [dq[i] for i in range(params.nq)]))


def barrier_objective(params, q, u, dq):
    """The step's barrier problem in problem_data's coordinates, at ``dq`` in q's."""
    Q, b, phi, J = problem_data(params, q, u)
    dq = in_com_coordinates(params, q, dq)
    return 0.5 * dq @ Q @ dq + b @ dq - params.rho * jnp.sum(jnp.log(phi + J @ dq))


# jitted whole (params a pytree argument): one compile per geometry, not one per operation
_PROBLEM_DATA = jax.jit(problem_data)
_IN_COM = jax.jit(in_com_coordinates)
_MIN_GAP = jax.jit(min_gap)
_BARRIER_GRADIENT = jax.jit(jax.grad(barrier_objective, argnums=3))  # with respect to dq


def test_barrier_gradient_vanishes_at_the_answer(params, jit_step):
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = contact_start(params, rng.uniform(-0.03, 0.03))
        u = rng.uniform(-1, 1, 2) * params.u_max
        r = jit_step(params, q, u)
        grad = _BARRIER_GRADIENT(params, q, u, r.dq)
        assert float(jnp.max(jnp.abs(grad))) < 1e-8  # N; forces are ~1 N


def test_matches_an_independent_interior_point_solver(params, jit_step):
    """IPOPT (through CasADi) on the barrier problem built from problem_data."""
    ca = pytest.importorskip("casadi")
    rng = np.random.default_rng(6)
    for _ in range(3):
        q = contact_start(params, rng.uniform(-0.03, 0.03), standoff=0.002)
        u = rng.uniform(-1, 1, 2) * params.u_max
        Q, b, phi, J = (np.asarray(a) for a in _PROBLEM_DATA(params, q, u))
        x = ca.MX.sym("dq", params.nq)
        gaps = ca.DM(phi) + ca.DM(J) @ x
        f = 0.5 * ca.dot(x, ca.DM(Q) @ x) + ca.dot(ca.DM(b), x) - params.rho * ca.sum1(ca.log(gaps))
        solver = ca.nlpsol("s", "ipopt", {"x": x, "f": f, "g": gaps}, {"print_time": 0, "ipopt": {"print_level": 0, "tol": 1e-12}})
        sol = solver(x0=np.zeros(params.nq), lbg=1e-12, ubg=np.inf)
        assert solver.stats()["success"]
        dz = _IN_COM(params, q, jit_step(params, q, u).dq)
        np.testing.assert_allclose(np.asarray(dz), np.asarray(sol["x"]).ravel(), atol=1e-7)


def finite_difference(f, x, eps):
    x = np.asarray(x, float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * eps))
    return np.stack(cols, axis=-1)


def _q_next(params, q, u, rho):
    return step(dataclasses.replace(params, rho=rho), q, u, rtol=1e-12).q_next


def _derivatives(params, q, u, rho, reverse):
    """q_next's Jacobians with respect to (q, u, rho) (forward mode), q_next itself (their
    primal) and, with ``reverse``, the gradient of q_next[2] with respect to q (reverse mode)."""
    def twice(q, u, rho):
        q_next = _q_next(params, q, u, rho)
        return q_next, q_next

    jacobians, q_next = jax.jacfwd(twice, argnums=(0, 1, 2), has_aux=True)(q, u, rho)
    return jacobians, q_next, jax.grad(lambda x: _q_next(params, x, u, rho)[2])(q) if reverse else None


# params a pytree argument: the presets of one geometry share this compile, which gives the
# values and both modes' derivatives (about half the cost of a jitted function for each)
_DERIVATIVES = jax.jit(_derivatives, static_argnames="reverse")


def check_gradients(params, q, u, rho, reverse=True):
    """The Jacobians of q_next against central differences (q and u: 1e-7, rho: 0.1 %) and,
    with ``reverse``, reverse mode against forward mode; returns d q_next / d q."""
    def f(q, u, rho):  # (jacobians, q_next, reverse-mode row) from one compile
        return _DERIVATIVES(params, jnp.asarray(q, jnp.float64), jnp.asarray(u, jnp.float64), rho, reverse=reverse)

    (jq, ju, jr), _, vjp = f(q, u, rho)
    np.testing.assert_allclose(jq, finite_difference(lambda x: f(x, u, rho)[1], q, 1e-7), atol=1e-5)
    np.testing.assert_allclose(ju, finite_difference(lambda x: f(q, x, rho)[1], u, 1e-7), atol=1e-5)
    fd_rho = (np.asarray(f(q, u, rho * 1.001)[1]) - np.asarray(f(q, u, rho / 1.001)[1])) / (rho * 1.001 - rho / 1.001)
    np.testing.assert_allclose(jr, fd_rho, rtol=1e-3, atol=1e-3)
    if reverse:  # reverse mode agrees with forward mode
        np.testing.assert_allclose(vjp, jq[2], atol=1e-10)
    return np.asarray(jq)


def test_gradients_match_finite_differences(params):
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = contact_start(params, rng.uniform(-0.03, 0.03), standoff=0.003)
        u = rng.uniform(-1, 1, 2) * params.u_max
        check_gradients(params, q, u, float(params.rho) * 10)


def test_jit_and_vmap_over_params_agree_with_single_calls(jit_step):
    params = preset("pusht")
    q = contact_start(params, 0.02)
    u = np.array([0.0, 0.02])
    rhos = jnp.array([1e-2, 1e-3, 1e-4])
    batched = jax.jit(jax.vmap(lambda rho: step(dataclasses.replace(params, rho=rho), q, u).q_next))(rhos)
    for rho, row in zip(rhos, batched):
        np.testing.assert_allclose(row, jit_step(params.replace(rho=float(rho)), q, u).q_next, atol=1e-12)
