"""The planner teacher's variants: labels that are a function of the state (no warm start),
MPPI's state-determined labels, and a teacher that plans on a smoother model than the one it
is executed in."""
import numpy as np
import pytest

import logpush_env  # noqa: F401
from agents.evaluation.suites import get_suite
from agents.teaching.teacher import load_teacher, teacher_actions
from logpush_env.params import preset
from logpush_env.vector_env import make_batched

# the shooting planners' worker: the same iLQR shapes as test_planner_expert's
pytestmark = pytest.mark.xdist_group("shooting")
OPTIONS = dict(horizon=12, iterations=5, final_iterations=10)
N = 2


def labels_along(expert, actions):
    """The expert's labels at the states of a box rollout from the first demo tasks that executes
    ``actions`` (steps, N, 2) whatever the labels; returns (labels (steps, N, 2), states)."""
    env = make_batched("box", N, rho=expert.rho)
    env.seed(int(get_suite("box/demos", N).seeds[0]))
    env.reset()
    expert.reset()
    labels, states = [], []
    for a in actions:
        states.append(np.asarray(env.states).copy())
        labels.append(teacher_actions(expert, env))
        env.step(a)
    return np.array(labels), np.array(states)


def test_state_determined_labels_depend_on_the_state_alone():
    """Without a warm start, a label is the same whoever met the state before: along a random
    trajectory each label equals a fresh expert's first label at that state; the same state met
    again (a rerun after other states) gets the same label."""
    actions = np.random.default_rng(0).uniform(-1, 1, (4, N, 2))
    options = dict(replan_every=1, warm_start=False, **OPTIONS)
    expert = load_teacher("ilqr", preset="box", planner_options=options)
    labels, states = labels_along(expert, actions)
    assert expert.plans == len(actions)
    again, _ = labels_along(expert, actions)  # the expert's last plans are of other states now
    np.testing.assert_array_equal(again, labels)
    fresh = load_teacher("ilqr", preset="box", planner_options=options)
    env = make_batched("box", N, rho=fresh.rho)
    for t in (1, 3):  # states met mid-trajectory, labelled by an expert that never saw the earlier ones
        fresh.reset()
        env.states = states[t]
        np.testing.assert_allclose(teacher_actions(fresh, env), labels[t], atol=1e-9)


def test_mppi_labels_are_its_iterations_first_control_at_that_state_alone():
    """The MPPI teacher: along a random trajectory each label is the first control of MPPI's
    iterations from the heuristic push at that state (``improve`` on it alone, the expert's
    key), the same when the states are met again; bad options are refused by name."""
    import jax

    from planners.initial_guess import heuristic_controls
    from planners.mppi import improve
    from planners.plan import target_goal

    options = dict(samples=8, horizon=6, iterations=3)
    expert = load_teacher("mppi", preset="box", planner_options=options)
    actions = np.random.default_rng(1).uniform(-1, 1, (3, N, 2))
    labels, states = labels_along(expert, actions)
    np.testing.assert_array_equal(labels_along(expert, actions)[0], labels)
    env = make_batched("box", N, rho=expert.rho)
    q, _, goals = env.layout.unpack_state(states[2])
    for i in range(N):
        goal = target_goal(expert.params, q[i], goals[i])
        alone = improve(expert.params, expert.options, q[i], goal, heuristic_controls(expert.params, q[i], goal, 6),
                        jax.random.PRNGKey(expert.options.seed), 3)
        np.testing.assert_allclose(labels[2, i], np.clip(alone.controls[0] / expert.params.u_max, -1, 1), atol=1e-12)
    for bad, name in ((dict(iterations=0), "iterations"), (dict(temperature=-1.0), "temperature"), (dict(horizn=5), "horizn")):
        with pytest.raises(ValueError, match=name):
            load_teacher("mppi", preset="box", planner_options=bad)


def test_a_smoothed_teacher_plans_at_its_rho_and_is_executed_at_the_presets():
    box = preset("box")
    smooth = load_teacher("ilqr", preset="box", planner_options=dict(final_rho=1e-2, **OPTIONS))
    assert smooth.rho == box.rho  # the env the labels are executed in keeps the preset's rho
    assert smooth.rho != 1e-2
    planned_at = load_teacher("ilqr", preset="box", planner_options=dict(rho=1e-2, **OPTIONS))
    actions = np.random.default_rng(1).uniform(-1, 1, (1, N, 2))
    labels, _ = labels_along(smooth, actions)
    ref, _ = labels_along(planned_at, actions)
    np.testing.assert_allclose(labels, ref, atol=1e-9)  # the same plans: made on the rho 1e-2 model
    hard, _ = labels_along(load_teacher("ilqr", preset="box", planner_options=OPTIONS), actions)
    assert not np.allclose(labels, hard, atol=1e-4)  # and not the preset's


def test_a_label_smoothed_over_translations_is_the_mean_of_the_translated_scenes_labels():
    """smooth_samples=M: the label is the mean of the fresh labels at the M translated scenes (its
    draws), the same for the same state; M = 1 is the unsmoothed teacher; bad settings are refused."""
    from planners.expert import translated_scene

    fresh = dict(replan_every=1, warm_start=False, **OPTIONS)
    smooth = load_teacher("ilqr", preset="box", planner_options=dict(smooth_samples=2, smooth_sigma=2e-3, **fresh))
    plain = load_teacher("ilqr", preset="box", planner_options=fresh)
    _, states = labels_along(plain, np.zeros((1, N, 2)))
    env = make_batched("box", N, rho=plain.rho)
    q, _, goals = env.layout.unpack_state(states[0])
    label = smooth.act_on_states(q, goals)
    moved = np.concatenate([translated_scene(q, np.broadcast_to(d, (N, 2))) for d in smooth.draws])
    each = plain.act_on_states(moved, np.tile(goals, (2, 1))).reshape(2, N, 2)
    np.testing.assert_allclose(label, each.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(smooth.act_on_states(q, goals), label, atol=1e-12)  # a function of the state
    assert np.abs(smooth.draws).max() > 0 and not np.allclose(each[0], each[1], atol=1e-6)
    one = load_teacher("ilqr", preset="box", planner_options=dict(smooth_samples=1, smooth_sigma=2e-3, **fresh))
    np.testing.assert_allclose(one.act_on_states(q, goals), plain.act_on_states(q, goals), atol=1e-12)
    for bad, words in [(dict(smooth_samples=2, smooth_sigma=1e-3), "replan_every=1"),
                       (dict(smooth_samples=0), "smooth_samples must be an integer >= 1, got 0"),
                       (dict(smooth_samples=2, smooth_sigma=-1.0, replan_every=1, warm_start=False), "smooth_sigma")]:
        with pytest.raises(ValueError, match=words):
            load_teacher("ilqr", preset="box", planner_options=bad)


def test_warm_start_must_be_a_boolean():
    with pytest.raises(ValueError, match="warm_start must be True or False, got 'no'"):
        load_teacher("ilqr", planner_options={"warm_start": "no"})


def test_teacher_demonstrations_go_on_to_the_success_threshold_they_are_given():
    """With ``success_threshold`` 0.97 every episode of the teacher ends at coverage >= 0.97 (the
    env's 0.95 ends them earlier) and keeps the steps of its 0.95 run as its start; a threshold
    outside (0, 1] is refused by name."""
    from agents.teaching.teacher import load_teacher, rollout_batch, teacher_demos
    from logpush_env.coverage import coverage

    params = preset("pusht_gym")
    teacher = load_teacher("models/pusht_gym_shac/seed_0")
    seeds = get_suite("pusht_gym/demos", 2).seeds
    plain, _ = rollout_batch(teacher, "pusht_gym", seeds, teacher.rho, 300)
    margin, _ = rollout_batch(teacher, "pusht_gym", seeds, teacher.rho, 300, success_threshold=0.97)
    for (q1, a1, goal, ok1), (q2, a2, _, ok2) in zip(plain, margin):
        assert ok1 and ok2
        final = [coverage(params.boxes, q[-1][2:5], goal) for q in (q1, q2)]
        assert 0.95 <= final[0] < 0.97 <= final[1]
        assert len(a2) > len(a1)
        np.testing.assert_array_equal(a2[: len(a1)], a1)  # the same teacher from the same states
    with pytest.raises(ValueError, match="success_threshold must be in \\(0, 1\\], got 1.5"):
        teacher_demos("models/pusht_gym_shac/seed_0", 1, "unused", success_threshold=1.5)


def toy_student(n_obs: int, seed: int = 0):
    """A small untrained state student (a fixed MLP, seeded)."""
    import torch

    from agents.imitation.student_policy import StudentAgent, StudentPolicy

    torch.manual_seed(seed)
    return StudentAgent(StudentPolicy("state", n_obs, [16], 32, 2), "state", "logpush_env/PushBox-v0", preset("box").rho)


def test_a_students_plan_is_what_it_commands_in_the_env():
    """The guide's controls from a state are the pusher displacements the student commands when
    it acts in the batched env from that state on (the same step, the same observations)."""
    from agents.teaching.student_plan import StudentPlan

    env = make_batched("box", N)
    env.seed(int(get_suite("box/demos", N).seeds[0]))
    obs, _ = env.reset()
    student = toy_student(obs.shape[1])
    q0, _, goals = env.layout.unpack_state(np.asarray(env.states))
    plan = StudentPlan(student, env.params, env.config, 5)(q0, goals)
    params, commanded = env.params, []
    for _ in range(5):
        q = env.layout.unpack_state(np.asarray(env.states))[0]
        action = student.act(obs)
        target = np.clip(q[:, :2] + np.clip(action, -1, 1) * params.u_max, -params.pusher_bound, params.pusher_bound)
        commanded.append(target - q[:, :2])
        obs = env.step(action)["obs"]
    assert plan.shape == (N, 5, 2)
    np.testing.assert_allclose(plan, np.stack(commanded, 1), atol=1e-9)
    assert np.abs(plan).max() > 0.1 * params.u_max  # the student moves: the comparison is not of zeros


def test_a_policy_guided_teacher_plans_near_its_guide():
    """With a guide, the teacher's plans start from the guide's controls and the guide term pulls
    them towards it: at large weights, the larger the nearer (small ones may settle in another
    local plan); at weight 0 the guide is ignored; a negative weight is refused by name."""
    actions = np.zeros((1, N, 2))
    reference = np.zeros((N, OPTIONS["horizon"], 2))
    reference[..., 0] = 0.8 * preset("box").u_max  # push along +x, whatever the task

    def distance(weight):
        expert = load_teacher("ilqr", preset="box", planner_options=dict(guide_weight=weight, **OPTIONS))
        expert.guide = lambda q, goals: reference
        labels, _ = labels_along(expert, actions)
        return np.abs(labels[0] * expert.params.u_max - reference[:, 0]).max(), labels

    plain, _ = labels_along(load_teacher("ilqr", preset="box", planner_options=OPTIONS), actions)
    d0, unguided = distance(0.0)
    np.testing.assert_array_equal(unguided, plain)
    d_small, _ = distance(100.0)
    d_large, _ = distance(1e3)
    assert d_large < d_small < d0
    assert d_large < 0.05 * preset("box").u_max
    with pytest.raises(ValueError, match="guide_weight must be a finite number >= 0, got -1"):
        load_teacher("ilqr", planner_options={"guide_weight": -1})


def test_dagger_guides_the_teacher_with_its_student():
    """From round 1 on, the student's rollouts give the teacher its guide: the student's own plan."""
    from agents.teaching.student_plan import StudentPlan
    from agents.teaching.student_training import collect

    teacher = load_teacher("ilqr", preset="box", planner_options=dict(guide_weight=1.0, replan_every=1, **OPTIONS))
    student = toy_student(make_batched("box", 1).layout.n_obs)
    seeds = get_suite("box/demos", N).seeds
    data = collect(teacher, student, "box", "state", seeds, teacher.rho, 0.0, 2, np.random.default_rng(0))
    assert isinstance(teacher.guide, StudentPlan) and teacher.guide.student is student
    assert data["labels"].shape == (2 * N, 2) and np.isfinite(data["labels"]).all()
