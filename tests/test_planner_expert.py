"""The iLQR MPC as a batched expert: its labels are the MPC's own actions along the
trajectory the rollout follows, the states that a student chose included."""
import gymnasium as gym
import numpy as np
import pytest

import logpush_env  # noqa: F401
from agents.evaluation.suites import get_suite
from agents.teaching.teacher import load_teacher, teacher_actions
from logpush_env.vector_env import make_batched
from planners.ilqr import ILQRController

# one xdist worker runs the shooting planners' modules: the single-env controller below has
# test_ilqr's and test_controllers' shapes and options, so its compile is theirs
pytestmark = pytest.mark.xdist_group("shooting")
OPTIONS = dict(horizon=12, iterations=5, final_iterations=10)


def test_labels_are_the_mpcs_own_actions_along_a_mixed_trajectory():
    """Two copies; at each step the executed action is the expert's label or, with
    probability 1/2, a random one (a student's).  A single-env ILQRController run along each
    copy's trajectory (the same executed actions) gives the same labels."""
    n, steps = 2, 8
    seeds = get_suite("box/demos", n).seeds
    expert = load_teacher("ilqr", preset="box", planner_options=dict(replan_every=3, **OPTIONS))
    env = make_batched("box", n, rho=expert.rho)
    env.seed(int(seeds[0]))
    env.reset()
    expert.reset()
    rng = np.random.default_rng(0)
    labels, executed = [], []
    for _ in range(steps):
        label = teacher_actions(expert, env)
        action = np.where(rng.random((n, 1)) < 0.5, label, rng.uniform(-1, 1, (n, 2)))
        labels.append(label)
        executed.append(action)
        env.step(action)
    assert expert.plans == -(-steps // 3)  # one batched plan per replan_every steps, for all copies
    labels, executed = np.array(labels), np.array(executed)
    assert not np.allclose(labels, executed)  # the trajectory left the expert's own
    for i in range(n):
        single = gym.make("logpush_env/PushBox-v0", rho=expert.rho)
        single.reset(seed=int(seeds[i]))
        mpc = ILQRController(single, replan_every=3, **OPTIONS)
        for t in range(steps):
            np.testing.assert_allclose(mpc.act(), labels[t, i], atol=1e-6)
            single.step(executed[t, i])


def test_a_stored_teacher_takes_no_planner_options():
    with pytest.raises(ValueError, match="no --preset or planner options"):
        load_teacher("models/pusht_gym_shac/seed_0", preset="pusht_gym")
    with pytest.raises(ValueError, match="replan_every"):
        load_teacher("ilqr", planner_options={"replan_every": 0})
