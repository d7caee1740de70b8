"""The label study's measures (agents.teaching.label_study) on label functions whose answer is
known: a linear teacher's sensitivity is its gain times the shift, smoothing a step teacher
flattens its step, and the student's fit tells a smooth function from noise."""
import numpy as np
import pytest

from agents.teaching import label_study as L
from planners.expert import translated_scene

RNG = np.random.default_rng(0)
Q = np.column_stack([RNG.uniform(-0.2, 0.2, (200, 4)), RNG.uniform(-np.pi, np.pi, 200)])
GOALS = np.tile([0.0, 0.0, np.pi / 4], (200, 1))
GAIN = np.array([[3.0, 0.0, -1.0, 0.0, 0.0], [0.0, 3.0, 0.0, -1.0, 0.0]])  # actions from pusher and block positions


def linear(q, goals):
    return np.asarray(q) @ GAIN.T


def step(q, goals):
    return np.column_stack([np.sign(q[:, 0]), np.zeros(len(q))])


def test_translation_moves_pusher_and_block_together_and_keeps_the_angle():
    shift = L.random_shifts(len(Q), 1e-3, seed=3)
    moved = translated_scene(Q, shift)
    np.testing.assert_allclose(np.linalg.norm(shift, axis=1), 1e-3)
    np.testing.assert_allclose(moved[:, 0:2] - Q[:, 0:2], shift)
    np.testing.assert_allclose(moved[:, 2:4] - moved[:, 0:2], Q[:, 2:4] - Q[:, 0:2], atol=1e-15)  # the pusher's place on the block
    np.testing.assert_array_equal(moved[:, 4], Q[:, 4])


def test_a_linear_teachers_sensitivity_is_its_gain_on_the_shift():
    """A translation by d moves both positions by d: the label moves by (3 - 1) d, |.| = 2 mm."""
    labels, median, mean = L.sensitivity(linear, Q, GOALS, size=1e-3)
    np.testing.assert_allclose(labels, linear(Q, GOALS))
    assert median == pytest.approx(2e-3, rel=1e-9) and mean == pytest.approx(2e-3, rel=1e-9)


def test_smoothing_keeps_a_constant_flattens_a_step_and_is_a_function_of_the_state():
    constant = L.smoothed(lambda q, g: np.ones((len(q), 2)), m=4, sigma=1e-3)
    np.testing.assert_allclose(constant(Q, GOALS), 1.0)
    near = np.column_stack([RNG.uniform(-5e-4, 5e-4, (200, 1)), Q[:, 1:]])  # pushers within 0.5 mm of the step
    soft = L.smoothed(step, m=64, sigma=2e-3)
    np.testing.assert_array_equal(soft(near, GOALS), soft(near, GOALS))  # the same draws every call
    assert L.sensitivity(soft, near, GOALS)[2] < 0.5 * L.sensitivity(step, near, GOALS)[2]  # mean change
    assert np.all(np.abs(soft(near, GOALS)[:, 0]) < 1.0)  # an average of both sides near the step
    with pytest.raises(ValueError, match="m=0"):
        L.smoothed(step, m=0, sigma=1e-3)


def test_the_students_fit_tells_a_smooth_teacher_from_noise_and_repeats_under_its_seed():
    obs = Q[:, :4]
    smooth = np.tanh(obs[:, :2] * 5.0)
    noise = RNG.uniform(-1, 1, (len(obs), 2))
    train_s, held_s = L.fit(obs, smooth, seed=0, updates=300)
    train_n, held_n = L.fit(obs, noise, seed=0, updates=300)
    assert held_s < 0.05 < 0.2 < held_n  # noise cannot be predicted on states left out (its variance: 1/3)
    assert L.fit(obs, smooth, seed=0, updates=300) == (train_s, held_s)
