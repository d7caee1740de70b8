"""Tests of MPPI on the step (box preset, a short horizon and few samples: one compile)."""
import jax
import numpy as np
import pytest

import logpush_env  # noqa: F401  (float64)
from logpush_env.params import preset
from logpush_env.scripted import push_start
from planners.mppi import MPPIOptions, improve, improve_batch, model_params, perturbations, shift

# one xdist worker runs the shooting planners' modules (--dist loadgroup): they share compiled shapes
pytestmark = pytest.mark.xdist_group("shooting")

OPTIONS = MPPIOptions(samples=32, horizon=10, noise=0.5)
ITERATIONS = 4


@pytest.fixture(scope="module")
def task():
    """The box 5 mm ahead of the pusher, the goal 4 cm further; the nominal stands still."""
    params = preset("box")
    start = push_start(params, block=(0.0, -0.1), standoff=0.005)
    return params, start, np.array([0.0, -0.06, 0.0]), np.zeros((OPTIONS.horizon, 2))


@pytest.fixture(scope="module")
def improved(task):
    params, start, goal, nominal = task
    return improve(params, OPTIONS, start, goal, nominal, jax.random.PRNGKey(0), ITERATIONS)


def test_mppi_improves_on_its_initial_sequence(improved):
    initial = improved.costs[0, 0]  # sample 0 of the first iteration: the nominal itself
    assert improved.cost < 0.5 * initial
    assert np.all(np.abs(improved.controls) <= preset("box").u_max)


def test_mppi_is_reproducible_with_a_seed(task, improved):
    params, start, goal, nominal = task
    again = improve(params, OPTIONS, start, goal, nominal, jax.random.PRNGKey(0), ITERATIONS)
    np.testing.assert_array_equal(again.controls, improved.controls)
    other = improve(params, OPTIONS, start, goal, nominal, jax.random.PRNGKey(1), ITERATIONS)
    assert not np.allclose(other.controls, improved.controls)


def test_a_batch_of_starts_with_one_key_is_each_start_improved_alone(task, improved):
    """Common random numbers: every start of the batch gets the perturbations that ``improve``
    draws from that key, so a start's result is its own (and a start met twice, the same)."""
    params, start, goal, nominal = task
    other = start + np.array([0.0, 0.01, 0.0, 0.01])  # the scene 1 cm along y
    starts, goals = np.stack([start, other, start]), np.stack([goal, goal + [0.0, 0.01, 0.0], goal])
    batch = improve_batch(params, OPTIONS, starts, goals, np.stack([nominal] * 3), jax.random.PRNGKey(0), ITERATIONS)
    np.testing.assert_allclose(batch[0], improved.controls, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(batch[0], batch[2])
    alone = improve(params, OPTIONS, other, goals[1], nominal, jax.random.PRNGKey(0), ITERATIONS)
    np.testing.assert_allclose(batch[1], alone.controls, rtol=0, atol=1e-12)


def test_coloured_perturbations_have_unit_std_and_are_correlated_in_time():
    white = np.asarray(perturbations(jax.random.PRNGKey(0), (512, 32, 2), 0.0))
    brown = np.asarray(perturbations(jax.random.PRNGKey(0), (512, 32, 2), 2.0))

    def lag_one(x):
        return float(np.mean(x[:, 1:] * x[:, :-1]) / np.mean(x * x))

    assert np.std(brown) == pytest.approx(1.0, rel=1e-6) and np.std(white) == pytest.approx(1.0, rel=0.05)
    assert abs(lag_one(white)) < 0.05 and lag_one(brown) > 0.7


def test_the_elite_of_an_iteration_is_a_candidate_of_the_next(task):
    params, start, goal, nominal = task
    options = OPTIONS.replace(keep_elite=True, noise_beta=2.0)
    out = improve(params, options, start, goal, nominal, jax.random.PRNGKey(0), ITERATIONS)
    np.testing.assert_allclose(out.costs[1:, 1], out.costs[:-1].min(axis=1), rtol=1e-9)
    assert out.cost < 0.5 * out.costs[0, 0]


def test_the_model_rho_is_the_option(task):
    params = task[0]
    assert model_params(params, OPTIONS).rho == params.rho
    assert model_params(params, OPTIONS.replace(model_rho=1e-8)).rho == 1e-8


def test_shift_drops_the_first_control_and_holds_still_at_the_end():
    controls = np.arange(8.0).reshape(4, 2)
    np.testing.assert_array_equal(shift(controls), [[2, 3], [4, 5], [6, 7], [0, 0]])


@pytest.mark.parametrize(
    "changes, bad",
    [(dict(samples=1), "1"), (dict(noise=0.0), "0.0"), (dict(temperature=-1.0), "-1.0"),
     (dict(model_rho=float("inf")), "inf"), (dict(horizon=2.0), "2.0"), (dict(sample=3), "sample"),
     (dict(noise_beta=-1.0), "-1.0"), (dict(keep_elite=1), "keep_elite"), (dict(keep_elite=True, samples=2), "samples")],
)
def test_bad_options_name_the_bad_value(changes, bad):
    with pytest.raises(ValueError, match=bad):
        OPTIONS.replace(**changes)
