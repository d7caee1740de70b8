"""The policy-gradient study (agents.first_order.gradient_study): its statistics on a linear
Gaussian case with a known gradient, its first-order gradients against central differences
of the same mean return on the box, and its argument checks."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import logpush_env  # noqa: F401  (float64)
from agents.first_order import gradient_study as G
from agents.first_order.iteration import n_obs, new_tasks
from agents.first_order.networks import Actor, Normalizer


def linear_gaussian(m: int, shift: float = 0.0, seed: int = 0):
    """J(u) = a . u with u = mu + sigma * eps: the first-order sample is a (+ shift, a bias), the
    score eps / sigma, and the true gradient with respect to mu is a."""
    rng = np.random.default_rng(seed)
    a, sigma = np.array([1.0, -2.0, 0.5, 0.0, 3.0]), 0.3
    eps = rng.standard_normal((m, a.size))
    returns = (sigma * eps) @ a + 7.0  # a constant the baseline must remove
    first = np.tile(a + shift, (m, 1))
    directions = np.eye(a.size)[:3]
    return returns, first, eps / sigma, directions, directions @ a


def test_statistics_agree_when_unbiased_and_flag_a_biased_first_order_estimate():
    unbiased = G.estimator_stats(*linear_gaussian(4000))
    assert unbiased["cosine"] > 0.95
    assert unbiased["bias_z"] < 5.0  # expected about 1
    assert unbiased["fd_cosine"] == pytest.approx(1.0) and unbiased["fd_ratio"] == pytest.approx(1.0)
    assert unbiased["fo_var"] == pytest.approx(0.0, abs=1e-12) and unbiased["zo_var"] > 1.0
    biased = G.estimator_stats(*linear_gaussian(4000, shift=2.0))
    assert biased["bias_z"] > 50.0
    assert biased["fd_cosine"] < 0.99


def test_non_finite_samples_are_dropped_and_counted():
    returns, first, score, directions, differences = linear_gaussian(50)
    first[3, 0] = np.nan
    stats = G.estimator_stats(returns, first, score, directions, differences)
    assert stats["samples"] == 50 and stats["finite"] == 49
    assert np.isfinite(stats["fo_norm"])


def test_first_order_mean_matches_central_differences_of_the_mean_return():
    spec = G._spec("logpush_env/PushBox-v0", 4)
    size = n_obs(spec.params, spec.config)
    actor, norm = Actor(size, (8,), "tanh", -1.0, jax.random.PRNGKey(0)), Normalizer.create(size)
    keys, env = new_tasks(spec.params, spec.config, jax.random.split(jax.random.PRNGKey(1), 4))
    env = jax.tree.map(lambda a: a[:, None], env)
    noise = jax.random.normal(jax.random.PRNGKey(2), (4, spec.window, 1, 2))
    args = (actor, norm, spec, env, keys[:, None], jnp.asarray(1e-2), noise)
    returns, first, score = G.sample_gradients(*args)
    assert returns.shape == (4,) and first.shape == score.shape and first.shape[0] == 4
    assert float(jnp.linalg.norm(first.mean(0))) > 1e-6
    directions = np.random.default_rng(3).standard_normal((3, first.shape[1]))
    directions = jnp.asarray(directions / np.linalg.norm(directions, axis=1, keepdims=True))
    differences = G.directional_differences(*args, directions, 1e-3)
    np.testing.assert_allclose(np.asarray(directions @ first.mean(0)), np.asarray(differences),
                               rtol=2e-2, atol=1e-3 * float(jnp.linalg.norm(first.mean(0))))


@pytest.mark.parametrize("kwargs, name", [(dict(samples=1), "samples"), (dict(rhos=(0.0,)), "rho"),
                                          (dict(windows=(0,)), "window")])
def test_bad_arguments_raise_value_errors_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=name):
        G.run_study("no/such/model", **kwargs)


def test_the_command_line_names_a_missing_model_in_one_line(cli_error, tmp_path):
    line = cli_error(["policy-gradients", "--model", str(tmp_path / "none"), "--quick", "--out", str(tmp_path)])
    assert line.startswith("logpush policy-gradients: error:") and "run.json" in line
