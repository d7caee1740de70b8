"""The controller interface: make_controller, options validation, and each planner's
controller in an ordinary Gymnasium reset/step loop (box preset, short horizons)."""
import numpy as np
import pytest

import logpush_env  # noqa: F401  (registers the ids)
from logpush_env.scripted import push_start
from planners import CONTROLLER_NAMES, ILQRController, MPCController, MPPIController, make_controller

# one xdist worker runs the shooting planners' modules (--dist loadgroup): they share compiled shapes
pytestmark = pytest.mark.xdist_group("shooting")

SMALL = {  # the same shapes as tests/test_ilqr.py and tests/test_mppi.py, so their compiles are shared
    "ipopt": dict(horizon=8, replan_every=3, min_horizon=4),
    "ilqr": dict(horizon=12, iterations=5, final_iterations=10, replan_every=3),
    "mppi": dict(samples=32, horizon=10, first_iterations=4, iterations=4),
}


def straight_task(env):
    """The box at (0, -0.1), the pusher 5 mm behind it; goal 4 cm ahead (+y)."""
    params = env.unwrapped.params
    return push_start(params, block=(0.0, -0.1), standoff=0.005), np.array([0.0, -0.06, params.fixed_angle])


def run(env, controller, steps):
    """Reset to the straight task and step ``controller`` up to ``steps`` times (the env
    terminates on success): the actions and the last info."""
    start, goal = straight_task(env)
    obs, _ = env.reset(options={"reset_to_state": start, "goal": goal})
    controller.reset()
    actions, info = [], {}
    for _ in range(steps):
        action = controller.act(obs)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return np.array(actions), info


def test_make_controller_names():
    assert CONTROLLER_NAMES == ("ipopt", "ilqr", "mppi", "global")


@pytest.mark.parametrize("name, cls", [("ipopt", MPCController), ("ilqr", ILQRController), ("mppi", MPPIController)])
def test_controllers_run_in_a_reset_step_loop(box_env, name, cls):
    controller = make_controller(name, box_env, **SMALL[name])
    assert isinstance(controller, cls)
    start, goal = straight_task(box_env)
    actions, info = run(box_env, controller, 7)
    steps = len(actions)
    assert steps == 7 or info["is_success"]
    assert actions.shape == (steps, 2) and np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)
    expected_plans = steps if name == "mppi" else -(-steps // 3)  # MPPI re-plans every step, the others every 3
    assert len(controller.plans) == expected_plans
    assert controller.planning_time_s > 0
    before = np.linalg.norm(start[2:4] - goal[:2])
    after = np.linalg.norm(box_env.unwrapped.q[2:4] - goal[:2])
    assert after < 0.5 * before  # seven steps of up to 2 cm push the box most of the 4 cm
    controller.reset()
    assert controller.plans == [] and controller.planning_time_s == 0


def test_mppi_episode_replays_with_its_seed(box_env):
    controller = make_controller("mppi", box_env, **SMALL["mppi"])
    first = run(box_env, controller, 3)[0]
    np.testing.assert_array_equal(run(box_env, controller, 3)[0], first)
    other = run(box_env, make_controller("mppi", box_env, seed=1, **SMALL["mppi"]), 3)[0]
    assert not np.allclose(other, first)


def test_unknown_controller_is_named(box_env):
    with pytest.raises(ValueError, match="rrt"):
        make_controller("rrt", box_env)


@pytest.mark.parametrize(
    "name, options, bad",
    [
        ("ipopt", dict(horizn=5), "horizn"),
        ("ilqr", dict(samples=5), "samples"),
        ("mppi", dict(schedule=(1e-3,)), "schedule"),
        ("ipopt", dict(replan_every=0), "0"),
        ("ilqr", dict(replan_every=-2), "-2"),
        ("ilqr", dict(fresh="yes"), "yes"),
        ("ilqr", dict(final_rho=0.0), "0.0"),
        ("mppi", dict(samples=0), "0"),
        ("mppi", dict(noise=float("nan")), "nan"),
        ("mppi", dict(replan_every=1.5), "1.5"),
    ],
)
def test_bad_options_name_the_bad_value(box_env, name, options, bad):
    with pytest.raises(ValueError, match=bad):
        make_controller(name, box_env, **options)
