"""Tests of iLQR on the differentiable step (box preset, short horizons: one compile per batch size)."""
import jax
import numpy as np
import pytest

import logpush_env  # noqa: F401  (registers the ids)
from logpush_env.scripted import push_start
from planners.ilqr import ILQROptions, box_qp, control_bounds, dynamics, iteration_rhos, solve

# one xdist worker runs the shooting planners' modules (--dist loadgroup): they share compiled shapes
pytestmark = pytest.mark.xdist_group("shooting")

HORIZON = 12
OPTIONS = ILQROptions(horizon=HORIZON, iterations=5, final_iterations=10)
NEXT = jax.jit(lambda p, q, u: dynamics(p, q, u, np.zeros(p.n_rows))[0])  # params are an argument: one compile
JACOBIANS = jax.jit(jax.jacfwd(lambda p, q, u: dynamics(p, q, u, np.zeros(p.n_rows))[0], argnums=(1, 2)))


def tasks(params):
    """Two straight pushes (the pusher 5 mm behind the box, the goal 4 cm and 5 cm ahead,
    from two places); the initial guess pushes straight at half speed."""
    starts = np.stack([push_start(params, block=(0.0, -0.1), standoff=0.005), push_start(params, block=(0.05, -0.12), standoff=0.005)])
    goals = np.array([[0.0, -0.06, params.fixed_angle], [0.05, -0.07, params.fixed_angle]])
    guess = np.tile([0.0, 0.5 * params.u_max], (HORIZON, 1))
    return starts, goals, np.stack([guess, guess])


@pytest.fixture(scope="module")
def batch(box_env):
    params = box_env.unwrapped.params
    starts, goals, guesses = tasks(params)
    return params, starts, goals, guesses, solve(params, starts, goals, guesses, OPTIONS)


def test_ilqr_lowers_the_cost_and_pushes_the_box_to_the_goal(batch):
    params, starts, goals, guesses, result = batch
    assert np.all(result.cost < 0.2 * result.costs[:, 0])
    for start, goal, states in zip(starts, goals, result.states):
        before = np.linalg.norm(start[2:4] - goal[:2])
        after = np.linalg.norm(states[-1, 2:4] - goal[:2])
        assert after < 0.1 * before  # measured: the block ends within a tenth of its start distance


def test_cost_never_rises_at_a_fixed_rho(batch):
    """Line search: an iteration on the same rho as the one before keeps or lowers the cost."""
    _, _, _, _, result = batch
    rhos = iteration_rhos(OPTIONS, 1e-4)
    same = np.flatnonzero(rhos[1:] == rhos[:-1]) + 1  # iterations i whose rho is iteration i-1's
    for costs in result.costs:
        assert np.all(costs[same + 1] <= costs[same] * (1 + 1e-12))
    assert result.accepted.any(axis=1).all()


def test_plan_is_the_env_rollout_within_the_limits(box_env, batch):
    params, starts, goals, _, result = batch
    assert np.all(np.abs(result.actions) <= 1.0 + 1e-12)
    np.testing.assert_allclose(result.controls, result.actions * params.u_max)
    env = box_env.unwrapped
    env.reset(options={"reset_to_state": starts[1], "goal": goals[1]})
    for k, action in enumerate(result.actions[1]):
        env.step(action)
        np.testing.assert_allclose(env.q, result.states[1, k + 1], atol=1e-8)


def test_a_plan_does_not_depend_on_the_other_tasks_of_its_batch(batch):
    """Task 1's plan does not depend on the task beside it: planned next to a copy of itself
    (the same batch shape, so no new compile) it is the plan it got next to task 0."""
    params, starts, goals, guesses, result = batch
    twice = [1, 1]
    again = solve(params, starts[twice], goals[twice], guesses[twice], OPTIONS)
    for k in range(2):
        np.testing.assert_allclose(again.controls[k], result.controls[1], atol=1e-10)
        np.testing.assert_allclose(again.costs[k], result.costs[1], rtol=1e-10)


@pytest.mark.parametrize("rho", [1e-3, 1e-5])
def test_step_jacobians_match_finite_differences(box_env, rho):
    """The Jacobians iLQR uses (jacfwd of the step: implicit-function derivatives) against
    central differences, in contact (pusher 1 mm from the box, pushing into it)."""
    params = box_env.unwrapped.params.replace(rho=rho)
    q = push_start(params, block=(0.0, -0.1), standoff=0.001) + np.array([0.004, 0.0, 0.0, 0.0])
    u = np.array([0.003, 0.012])
    A, B = JACOBIANS(params, q, u)
    eps = 1e-7
    for jac, x, other, first in ((A, q, u, True), (B, u, q, False)):
        for i in range(len(x)):
            e = np.zeros(len(x))
            e[i] = eps
            plus = NEXT(params, x + e, other) if first else NEXT(params, other, x + e)
            minus = NEXT(params, x - e, other) if first else NEXT(params, other, x - e)
            np.testing.assert_allclose(np.asarray(jac)[:, i], (np.asarray(plus) - np.asarray(minus)) / (2 * eps), atol=2e-5)


def test_controls_keep_the_pusher_in_the_workspace(box_env):
    """The bounds iLQR plans within, and the model it rolls out, stop the commanded pusher
    at the workspace edge like the env's action does."""
    params = box_env.unwrapped.params
    bound = params.workspace - params.pusher_radius
    q = np.array([bound - 0.005, 0.0, -0.2, -0.2])  # 5 mm from the +x edge, far from the box
    lo, hi = (np.asarray(b) for b in control_bounds(params, q))
    np.testing.assert_allclose([lo[0], hi[0], lo[1], hi[1]], [-params.u_max, 0.005, -params.u_max, params.u_max])
    q_next = np.asarray(NEXT(params, q, np.array([params.u_max, 0.0])))
    box_env.unwrapped.reset(options={"reset_to_state": q, "goal": np.zeros(3)})
    box_env.unwrapped.step(np.array([1.0, 0.0]))
    np.testing.assert_allclose(q_next, box_env.unwrapped.q, atol=1e-12)
    assert abs(q_next[0] - bound) < 1e-5  # the command stops at the edge (the box's far barrier adds microns)


def test_box_qp_matches_a_grid_search():
    rng = np.random.default_rng(0)
    qp = jax.jit(box_qp)
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 401), np.linspace(-1, 1, 401)), -1).reshape(-1, 2)
    for _ in range(20):
        L = rng.normal(size=(2, 2))
        H, g = L @ L.T + 0.1 * np.eye(2), 3 * rng.normal(size=2)
        lo, hi = -rng.uniform(0.1, 1, 2), rng.uniform(0.1, 1, 2)
        x, free = qp(H, g, lo, hi)
        inside = grid[np.all((grid >= lo) & (grid <= hi), axis=1)]
        values = 0.5 * np.einsum("ni,ij,nj->n", inside, H, inside) + inside @ g
        x = np.asarray(x)
        assert 0.5 * x @ H @ x + g @ x <= values.min() + 1e-9
        assert np.all((x >= lo - 1e-12) & (x <= hi + 1e-12))
        assert np.all(np.asarray(free) == ((x > lo) & (x < hi)))


@pytest.mark.parametrize(
    "changes, bad",
    [(dict(horizon=0), "0"), (dict(schedule=(1e-4, 1e-3)), "0.001"), (dict(mu0=-1.0), "-1.0"),
     (dict(w_angle=float("nan")), "nan"), (dict(final_iterations=2.5), "2.5"), (dict(smoothing=-0.01), "-0.01")],
)
def test_bad_options_name_the_bad_value(changes, bad):
    with pytest.raises(ValueError, match=bad):
        OPTIONS.replace(**changes)


def test_unknown_option_is_named():
    with pytest.raises(ValueError, match="horizn"):
        OPTIONS.replace(horizn=3)
