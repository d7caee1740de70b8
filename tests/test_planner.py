"""Tests of the contact-implicit planner (small horizons, so the file runs in seconds)."""
import gymnasium as gym
import numpy as np
import pytest

import logpush_env  # noqa: F401  (registers the ids)
from logpush_env.scripted import push_start
from planners import MPCController, PlanOptions, plan

# one xdist worker runs this module (--dist loadgroup): its module fixtures and compiles are made once
pytestmark = pytest.mark.xdist_group("ipopt")


@pytest.fixture(scope="module")
def smoothed_box_env():
    """The box env on the geometry of the planner's default final round."""
    env = gym.make("logpush_env/PushBox-v0", smoothing=PlanOptions().final_smoothing)
    yield env
    env.close()


def straight_task(env):
    """The box at (0, -0.1), the pusher 5 mm behind it; goal 4 cm ahead (+y)."""
    params = env.unwrapped.params
    start = push_start(params, block=(0.0, -0.1), standoff=0.005)
    return start, np.array([0.0, -0.06, params.fixed_angle])


@pytest.fixture(scope="module")
def straight_plan(box_env):
    start, goal = straight_task(box_env)
    return start, goal, plan(box_env, start, goal, horizon=12)


def test_small_problem_solves_to_ipopt_success(straight_plan):
    start, goal, result = straight_plan
    assert result.success, result.status
    assert result.status == "Solve_Succeeded"
    assert [r.smoothing for r in result.rounds] == [PlanOptions().smoothing, PlanOptions().final_smoothing]
    assert all(r.violation < 1e-6 for r in result.rounds)
    before = np.linalg.norm(start[2:4] - goal[:2])
    after = np.linalg.norm(result.states[-1, 2:4] - goal[:2])
    assert after < 0.25 * before  # the block was pushed most of the way


def test_plan_shapes_and_units(box_env, straight_plan):
    _, _, result = straight_plan
    params = box_env.unwrapped.params
    assert result.actions.shape == (12, 2) and result.states.shape == (13, params.nq)
    assert np.all(np.abs(result.actions) <= 1.0)
    np.testing.assert_allclose(result.controls, result.actions * params.u_max)


def test_each_planned_step_is_the_env_step(box_env, straight_plan, jit_step):
    _, _, result = straight_plan
    params = box_env.unwrapped.params.replace(smoothing=result.rounds[-1].smoothing)
    for k in range(len(result.actions)):
        nxt = jit_step(params, result.states[k], result.controls[k]).q_next
        np.testing.assert_allclose(np.asarray(nxt), result.states[k + 1], atol=1e-7)


def assert_replays(env, start, goal, result):
    env.reset(options={"reset_to_state": start, "goal": goal})
    for k, action in enumerate(result.actions):
        env.step(action)
        np.testing.assert_allclose(env.unwrapped.q, result.states[k + 1], atol=1e-6)


def test_smoothed_plan_replays_in_the_same_smoothed_env(smoothed_box_env, straight_plan):
    start, goal, result = straight_plan
    assert_replays(smoothed_box_env, start, goal, result)


def test_plan_on_the_env_geometry_replays_in_the_exact_env(box_env):
    start, goal = straight_task(box_env)
    result = plan(box_env, start, goal, horizon=12, final_smoothing=None)
    assert result.success, result.status
    assert result.rounds[-1].smoothing == 0.0
    assert_replays(box_env, start, goal, result)


def test_rho_continuation_lowers_rho_round_by_round(box_env):
    start, goal = straight_task(box_env)
    result = plan(box_env, start, goal, horizon=8, schedule=(1e-2, 1e-3))
    rhos = [r.rho for r in result.rounds]
    assert rhos == [1e-2, 1e-3, box_env.unwrapped.rho]
    assert [r.smoothing for r in result.rounds] == [0.005, 0.005, 0.0005]  # smooth early rounds, the final smoothing last
    assert all(r.iterations > 0 for r in result.rounds)


@pytest.mark.parametrize(
    "options, bad",
    [
        (dict(horizon=-3), "-3"),
        (dict(solver="snopt"), "snopt"),
        (dict(schedule=(1e-4, 1e-3)), "0.001"),
        (dict(schedule=(1e-3, -1.0)), "-1.0"),
        (dict(w_position=float("nan")), "nan"),
        (dict(smoothing=-0.001), "-0.001"),
        (dict(final_smoothing=float("inf")), "inf"),
        (dict(horizn=10), "horizn"),
    ],
)
def test_bad_options_name_the_bad_value(box_env, options, bad):
    with pytest.raises(ValueError, match=bad):
        plan(box_env, np.zeros(4), **options)


def test_bad_start_is_rejected(box_env):
    with pytest.raises(ValueError, match="shape"):
        plan(box_env, np.zeros(3), horizon=4)


def test_failure_is_reported_not_raised(box_env):
    start, goal = straight_task(box_env)
    result = plan(box_env, start, goal, horizon=8, max_iter=1, max_iter_later=1)
    assert not result.success
    assert "Maximum" in result.status
    assert result.actions.shape == (8, 2) and np.all(np.isfinite(result.actions))


@pytest.mark.parametrize("fresh", [False, True])
def test_mpc_runs_as_a_policy_and_reset_forgets(box_env, fresh):
    start, goal = straight_task(box_env)
    controller = MPCController(box_env, replan_every=3, min_horizon=4, fresh=fresh, horizon=8)
    obs, _ = box_env.reset(options={"reset_to_state": start, "goal": goal})
    for _ in range(5):
        action = controller.act(obs)
        assert action.shape == (2,) and np.all(np.abs(action) <= 1.0)
        obs, *_ = box_env.step(action)
    assert len(controller.plans) == 2  # planned at step 0, re-planned at step 3
    assert controller.plans[1].actions.shape == (5, 2)  # shrinking horizon: 8 - 3 steps left
    assert controller.plans[1].rounds[-1].rho == box_env.unwrapped.rho
    if not fresh:  # the warm re-plan: one round at the final rho
        assert len(controller.plans[1].rounds) == 1
    controller.reset()
    assert controller.plans == []


@pytest.mark.parametrize("options, bad", [(dict(replan_every=0), "0"), (dict(fresh="yes"), "yes")])
def test_mpc_rejects_bad_options(box_env, options, bad):
    with pytest.raises(ValueError, match=bad):
        MPCController(box_env, **options)


def test_fatrop_finds_the_same_plan(box_env, straight_plan):
    start, goal, ipopt_result = straight_plan
    result = plan(box_env, start, goal, horizon=12, solver="fatrop")
    assert result.success, result.status
    np.testing.assert_allclose(result.states[-1], ipopt_result.states[-1], atol=1e-4)
