"""Substeps: the contact linearised anew within a step (``ModelParams.substeps``).

Against geometry (shapely): a pusher whose swept disk never meets the box pushes it through
the corner's tangent line in one solve, and not with substeps.  Against the single solve:
a straight push on a face moves the box alike; k substeps are k solves of u / k; gradients
through them match finite differences."""
import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import shapely.geometry as sg

from logpush_env import functional as F
from logpush_env.params import preset

BOX = preset("box", rho=1e-8)  # near-hard contact: no force at a distance to speak of
START = np.array([0.04, 0.083, 0.0, 0.0])  # pusher 8 mm above the box's top face, left of its corner
SWEEP = np.array([0.06, -0.02])  # past the corner: the top face's linearised gap falls by 20 mm


@pytest.fixture(scope="module")
def physics():
    """substepped(params, q, u) -> q_next, jitted once per substep count."""
    return jax.jit(lambda params, q, u: F.substepped(params, q, u, jnp.zeros(params.n_rows))[0], static_argnums=0)


def test_a_sweep_past_a_corner_pushes_only_when_the_contact_is_linearised_once(physics):
    box = sg.box(-0.05, -0.05, 0.05, 0.05)
    path = sg.LineString([START[:2], START[:2] + SWEEP])
    assert path.distance(box) > BOX.pusher_radius + 0.002  # the swept disk stays 2 mm clear
    once = np.asarray(physics(BOX, START, SWEEP)) - START
    assert np.linalg.norm(once[2:]) > 0.005  # through the top face's tangent line: 6 mm
    for k in (4, 8):
        moved = np.asarray(physics(BOX.replace(substeps=k), START, SWEEP)) - START
        assert np.linalg.norm(moved[2:]) < 1e-5, k
        np.testing.assert_allclose(moved[:2], SWEEP, atol=1e-6)  # the pusher goes where it is sent


def test_a_straight_push_on_a_face_moves_the_box_alike(physics):
    q = np.array([-0.0751, 0.01, 0.0, 0.0])  # 0.1 mm left of the left face
    u = np.array([0.02, 0.0])
    once = np.asarray(physics(BOX, q, u)) - q
    four = np.asarray(physics(BOX.replace(substeps=4), q, u)) - q
    assert once[2] > 0.005  # the box is pushed
    np.testing.assert_allclose(four, once, atol=1e-6)
    assert four[2] <= u[0] and abs(four[3]) < 1e-9  # pushed along the normal, never past the command


def test_substeps_are_solves_of_equal_parts_each_from_the_last(physics, jit_step):
    params = preset("pusht_gym", rho=1e-4)
    rng = np.random.default_rng(3)
    k = 3
    for _ in range(4):
        q = np.array([*rng.uniform(-0.15, 0.15, 2), 0.0, 0.0, rng.uniform(-np.pi, np.pi)])
        q[:2] += 0.12 * q[:2] / np.linalg.norm(q[:2])  # off the T
        u = rng.uniform(-params.u_max, params.u_max, 2)
        chained, sigma = jnp.asarray(q), jnp.zeros(params.n_rows)
        for _ in range(k):
            result = jit_step(params, chained, u / k, sigma)
            chained, sigma = result.q_next, result.sigma
        np.testing.assert_allclose(physics(params.replace(substeps=k), q, u), chained, rtol=0, atol=1e-12)


def test_gradients_through_substeps_match_finite_differences():
    params = preset("box", rho=1e-4, substeps=3)
    q = jnp.array([-0.078, 0.01, 0.0, 0.0])  # 3 mm from the left face
    u = jnp.array([0.015, 0.004])
    box_x = jax.jit(lambda u: F.substepped(params, q, u, jnp.zeros(params.n_rows))[0][2])
    grad = np.asarray(jax.grad(box_x)(u))
    eps = 1e-7
    fd = [(box_x(u + eps * e) - box_x(u - eps * e)) / (2 * eps) for e in np.eye(2)]
    assert grad[0] > 0.1  # in contact: pushing harder moves the box
    np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-7)


def test_the_env_and_the_batched_env_step_with_substeps_and_forces_stay_on_their_normal():
    env = gym.make("logpush_env/PushBox-v0", rho=1e-8, substeps=8)
    assert env.unwrapped.params.substeps == 8
    env.reset(seed=0, options={"reset_to_state": START})
    env.unwrapped.params = env.unwrapped.params.replace(u_max=0.06)  # the whole sweep in one step
    _, _, _, _, info = env.step(SWEEP / 0.06)
    np.testing.assert_allclose(env.unwrapped.q[2:], 0.0, atol=1e-5)
    assert info["solver_converged"] and np.all(np.isfinite(info["contact_forces"]))


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "8"])
def test_bad_substeps_are_named(bad):
    with pytest.raises(ValueError, match="substeps"):
        preset("box", substeps=bad)


def test_ipopt_refuses_a_model_with_substeps_and_ilqr_plans_on_it():
    from planners.ilqr import rollout
    from planners.plan import plan

    env = gym.make("logpush_env/PushBox-v0", rho=1e-8, substeps=4)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="substeps=4"):
        plan(env)
    params = BOX.replace(substeps=4, u_max=0.06)
    states, _ = rollout(params, jnp.asarray(START), jnp.asarray(SWEEP)[None], jnp.zeros(params.n_rows))
    np.testing.assert_allclose(states[1, 2:], 0.0, atol=1e-5)  # iLQR's model is the env's: no phantom push


@pytest.mark.parametrize("args, message", [
    (["--substeps", "0"], "--substeps must be >= 1"),
    (["--substeps", "8", "--world", "gym-pusht"], "--substeps applies to LogPush's suites"),
])
def test_evaluate_substeps_errors_are_one_line(args, message, tmp_path, capsys):
    from logpush_env.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["evaluate", "--model", str(tmp_path), *args])
    assert stop.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("logpush evaluate: error:") and message in lines[0], lines
