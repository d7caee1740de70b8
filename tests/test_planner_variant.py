"""The seed paper's relaxed-complementarity transcription (``complementarity="relaxed"``):
its plans are the env's dynamics like the default's, and s lambda = rho holds."""
import math

import gymnasium as gym
import numpy as np
import pytest

import logpush_env  # noqa: F401  (registers the ids)
from logpush_env.scripted import push_start
from planners import MPCController, PlanOptions, plan

# one xdist worker runs this module (--dist loadgroup): its module fixtures and compiles are made once
pytestmark = pytest.mark.xdist_group("ipopt_variant")


@pytest.fixture(scope="module")
def smoothed_box_env():
    """The box env on the geometry of the planner's default final round."""
    env = gym.make("logpush_env/PushBox-v0", smoothing=PlanOptions().final_smoothing)
    yield env
    env.close()


@pytest.fixture(scope="module")
def task(smoothed_box_env):
    """The box at (0, -0.1), the pusher 5 mm behind it; goal 4 cm ahead (+y)."""
    params = smoothed_box_env.unwrapped.params
    return push_start(params, block=(0.0, -0.1), standoff=0.005), np.array([0.0, -0.06, params.fixed_angle])


@pytest.fixture(scope="module")
def plans(smoothed_box_env, task):
    start, goal = task
    return {c: plan(smoothed_box_env, start, goal, horizon=12, complementarity=c) for c in ("log_domain", "relaxed")}


def test_relaxed_plan_converges_with_two_sigma_blocks(smoothed_box_env, plans):
    result = plans["relaxed"]
    n_rows = smoothed_box_env.unwrapped.params.n_rows
    assert result.success, result.status
    assert result.sigma.shape == (12, 2 * n_rows) and plans["log_domain"].sigma.shape == (12, n_rows)
    assert all(r.violation < 1e-6 for r in result.rounds)


def test_relaxed_complementarity_holds_at_the_solution(smoothed_box_env, plans):
    """sigma + sigma_lambda = 0, i.e. gap * force = rho for every row and step."""
    result = plans["relaxed"]
    n_rows, rho = smoothed_box_env.unwrapped.params.n_rows, result.rounds[-1].rho
    gap_sigma, force_sigma = result.sigma[:, :n_rows], result.sigma[:, n_rows:]
    np.testing.assert_allclose(gap_sigma + force_sigma, 0.0, atol=1e-7)
    s, lam = math.sqrt(rho) * np.exp(gap_sigma), math.sqrt(rho) * np.exp(force_sigma)
    np.testing.assert_allclose(s * lam, rho, rtol=1e-6)


def test_relaxed_plan_is_the_env_step_and_replays(smoothed_box_env, task, plans, jit_step):
    start, goal = task
    for name, result in plans.items():
        params = smoothed_box_env.unwrapped.params
        for k in range(len(result.actions)):
            nxt = jit_step(params, result.states[k], result.controls[k]).q_next
            np.testing.assert_allclose(np.asarray(nxt), result.states[k + 1], atol=1e-7, err_msg=name)
        smoothed_box_env.reset(options={"reset_to_state": start, "goal": goal})
        for k, action in enumerate(result.actions):
            smoothed_box_env.step(action)
            np.testing.assert_allclose(smoothed_box_env.unwrapped.q, result.states[k + 1], atol=1e-6, err_msg=name)


def test_relaxed_plan_solves_the_same_problem(plans):
    """Same NLP after eliminating sigma_lambda: the two optima's costs agree closely."""
    a, b = plans["log_domain"].rounds[-1].cost, plans["relaxed"].rounds[-1].cost
    assert abs(a - b) <= 0.05 * max(abs(a), abs(b))


def test_relaxed_mpc_warm_starts_carry_both_sigmas(smoothed_box_env, task):
    start, goal = task
    controller = MPCController(smoothed_box_env, replan_every=4, min_horizon=8, fresh=False, horizon=12, complementarity="relaxed")
    smoothed_box_env.reset(options={"reset_to_state": start, "goal": goal})
    for _ in range(8):
        smoothed_box_env.step(controller.act(None))
    n_rows = smoothed_box_env.unwrapped.params.n_rows
    assert len(controller.plans) == 2 and all(p.sigma.shape[1] == 2 * n_rows for p in controller.plans)
    assert controller.plans[-1].success, controller.plans[-1].status


def test_unknown_complementarity_raises():
    with pytest.raises(ValueError, match="'lcp'"):
        PlanOptions(complementarity="lcp")
