"""The global planner (planners.global_rrt): a T behind a disk, which the local extension
alone (always towards the goal, no contact sampling) cannot pass and the RRT passes to the
env's success threshold; determinism under a seed; bad options refused."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from logpush_env.params import preset
from planners import CONTROLLER_NAMES, GlobalOptions
from planners.global_rrt import local_rollout, search

pytestmark = pytest.mark.xdist_group("global_planner")

PARAMS = preset("pusht", disks=((0.0, 0.0, 0.06),))  # a disk between start and goal
Q0 = np.array([-0.36, 0.0, -0.22, 0.0, -math.pi / 2])  # pusher behind the T, the T left of the disk
GOAL = np.array([0.22, 0.0, -math.pi / 2])  # right of it, same angle
GLOBAL = GlobalOptions(extensions=200, handoff=None, approach_bias=0.0, rho_smooth=1e-2, local_steps=0)  # the RRT alone
ILQR = dict(horizon=12, iterations=5, final_iterations=10)  # a small local MPC: one compile


@pytest.fixture(scope="module")
def searches():
    local = search(PARAMS, Q0, GOAL, GLOBAL.replace(goal_bias=1.0, approach_bias=0.0, contact_prob=0.0, extensions=30))
    return local, search(PARAMS, Q0, GOAL, GLOBAL), search(PARAMS, Q0, GOAL, GLOBAL)


def test_the_local_extension_is_stuck_on_the_disk_and_the_rrt_passes_it(searches):
    local, first, _ = searches
    assert not local.solved and local.coverage < 0.1
    assert local.states[-1, 2] < -0.1  # held left of the disk
    assert first.solved and first.coverage >= 0.95
    assert len(first.controls) <= 300 and first.extensions < GLOBAL.extensions
    assert np.max(np.abs(first.controls)) <= PARAMS.u_max + 1e-12
    assert len(first.states) == len(first.controls) + 1
    np.testing.assert_array_equal(first.states[0], Q0)


def test_the_search_is_deterministic_under_its_seed(searches):
    _, first, again = searches
    np.testing.assert_array_equal(first.controls, again.controls)
    assert first.nodes == again.nodes


def test_the_controller_is_named():
    assert "global" in CONTROLLER_NAMES


@pytest.mark.parametrize("change", [
    dict(rho_smooth=0.0), dict(extensions=0), dict(goal_bias=1.5), dict(contact_prob=-0.1), dict(metric_eps=-1.0),
    dict(handoff=2.0), dict(approach_bias=0.9), dict(neighbours=0), dict(seed=-1), dict(search_time_s=0.0), dict(extend_steps=2.5), dict(horizon=0),
    dict(entry=-0.1), dict(entry_tolerance=(0.005,)), dict(entry_tolerance=(0.005, 0.0)),
    dict(local_steps=-1), dict(local_steps=2.5), dict(attempts=0),
])
def test_bad_options_are_refused_by_name(change):
    name = next(iter(change))
    with pytest.raises(ValueError, match=name):
        GlobalOptions(**change)


def test_where_the_local_mpc_reaches_the_search_is_its_path_and_the_controller_retraces_it_in_the_env():
    """In free space the local MPC reaches the hand-off: the search's answer is its path, with
    no tree, and the GlobalController, played in the env, takes the same states (it is that
    MPC, as ILQRController)."""
    import gymnasium as gym

    from planners.global_rrt import GlobalController

    options = GlobalOptions(local_steps=100, extensions=50, **ILQR)
    q0, goal = np.array([-0.1, 0.0, 0.0, 0.0, -math.pi / 2]), np.array([0.06, 0.0, -math.pi / 2])
    env = gym.make("logpush_env/PushT-v0", random_goal=True)
    env.reset(options={"reset_to_state": q0, "goal": goal})
    params = env.unwrapped.params
    states, controls, cover = local_rollout(params, q0, goal, options, options.handoff)
    assert len(controls) > 10 and cover.max() >= options.handoff  # more than one plan, reached
    found = search(params, q0, goal, options)
    first = int(np.argmax(cover >= options.handoff)) + 1
    assert found.solved and found.local and found.extensions == 0 and found.nodes == 1
    np.testing.assert_array_equal(found.controls, controls[:first])
    np.testing.assert_array_equal(found.states[1:], states[:first])
    ends = []
    for attempts in (1, 3):  # closed loop, and simulated first then replayed: the same episode
        env.reset(options={"reset_to_state": q0, "goal": goal})
        controller = GlobalController(env, options=options.replace(attempts=attempts))
        for t, state in enumerate(states):
            terminated = env.step(controller.act())[2]
            np.testing.assert_allclose(env.unwrapped.q, state, atol=1e-6)
            if terminated:  # the goal reached
                break
        ends.append(t)
        assert controller.search_result.local
    assert ends[0] == ends[1] and controller.attempts_made == 1  # the first simulated attempt succeeded


def test_the_attempts_stop_at_the_first_success_and_else_play_the_best(monkeypatch):
    import gymnasium as gym

    from planners.global_rrt import GlobalController

    env = gym.make("logpush_env/PushT-v0")
    env.reset(seed=0)
    cases = (([(False, 0.3), (False, 0.5), (False, 0.4)], 1, 3),  # none succeeds: the best coverage
             ([(False, 0.3), (True, 0.96), (True, 0.99)], 1, 2))  # the first success, not the best
    for outcomes, chosen, made in cases:
        controller = GlobalController(env, replan_every=2, attempts=3)
        simulated = SimpleNamespace(search_result=SimpleNamespace(wall_time_s=0.0))
        monkeypatch.setattr(controller, "_attempt", lambda k: (np.full((4, 2), k / 10), *outcomes[k], simulated))
        played = [controller.act() for _ in range(5)]
        assert controller.attempts_made == made
        np.testing.assert_array_equal(played, [[chosen / 10] * 2] * 4 + [[0.0, 0.0]])  # then zeros


def test_attempts_need_a_logpush_env():
    import gymnasium as gym

    from planners.global_rrt import GlobalController

    with pytest.raises(ValueError, match="attempts=2"):
        GlobalController(gym.make("CartPole-v1"), attempts=2)


def test_where_the_local_mpc_does_not_reach_the_search_is_the_rrts(searches, monkeypatch):
    from planners import global_rrt

    _, first, _ = searches
    calls = []

    def short_of_the_goal(params, q0, goal, options, threshold):  # a local MPC that stalls at coverage 0.5
        calls.append(threshold)
        return np.tile(q0, (3, 1)), np.zeros((3, 2)), np.full(3, 0.5)

    monkeypatch.setattr(global_rrt, "local_rollout", short_of_the_goal)
    seeded = search(PARAMS, Q0, GOAL, GLOBAL.replace(local_steps=20))
    assert calls == [0.95] and not seeded.local and seeded.solved
    np.testing.assert_array_equal(seeded.controls, first.controls)
    assert seeded.nodes == first.nodes


def test_unknown_options_are_refused():
    with pytest.raises(ValueError, match="bogus"):
        GLOBAL.replace(bogus=1)


def test_the_entry_pose_lies_straight_out_of_the_slots_pocket_and_the_tracking_passes_it_once():
    import gymnasium as gym

    from logpush_env import hard_tasks as H
    from logpush_env.registration import HARD_ID
    from planners.global_rrt import GlobalController, entry_pose

    slot = H.kind_params("slot")
    goal = H.slot_geometry(slot)[0]
    np.testing.assert_allclose(entry_pose(slot, goal, 0.12), goal + [0.0, 0.12, 0.0], atol=1e-9)  # the pocket opens upwards
    assert entry_pose(slot, goal, 0.0) is None and entry_pose(preset("pusht"), goal, 0.12) is None  # no entry, no world
    env = gym.make(HARD_ID)
    seed = next(s for s in range(2_000_000, 2_000_010) if H.kind_of(s) == "slot")
    env.reset(seed=seed)
    controller = GlobalController(env, entry=0.12, entry_tolerance=(0.005, 0.03))
    controller._entry = entry = entry_pose(env.unwrapped.params, goal, 0.12)
    far = np.array([0.0, 0.0, *(entry + [0.0, 0.006, 0.0])])  # 6 mm off: still the entry
    np.testing.assert_array_equal(controller._after_path(far), entry)
    near = np.array([0.0, 0.0, *(entry + [0.003, 0.0, 0.02])])  # within both tolerances: on to the goal, for good
    np.testing.assert_allclose(controller._after_path(near)[:2], goal[:2])
    np.testing.assert_allclose(controller._after_path(far)[:2], goal[:2])
