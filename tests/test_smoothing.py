"""The smoothing study's pieces on tiny sizes (one compiled shape): the physics of the
gradients it plots, the estimators, and its files."""
import jax
import numpy as np
import pytest

import logpush_env  # noqa: F401  (float64)
from logpush_env.params import preset
from planners import smoothing

# one xdist worker runs this module (--dist loadgroup): its module fixtures and compiles are made once
pytestmark = pytest.mark.xdist_group("smoothing")

TINY = dict(smoothing.QUICK, rhos=(1e-3, smoothing.HARD_RHO), sigmas=(2e-3,), u_points=9, samples=64,
            counts=(8, 128), repeats=32)


@pytest.fixture(scope="module")
def gradients():
    return smoothing.gradient_rows(TINY, jax.random.PRNGKey(0))


@pytest.fixture(scope="module")
def variances():
    return smoothing.variance_rows(TINY, jax.random.PRNGKey(1))


def curve(rows, method, rho=None, sigma=None):
    sel = [r for r in rows if r["method"] == method and (rho is None or r["rho"] == rho) and (sigma is None or r["sigma"] == sigma)]
    return np.array([r["u_y"] for r in sel]), np.array([r["value"] for r in sel]), np.array([r["slope"] for r in sel])


def test_near_hard_gradient_is_zero_before_contact_and_the_stiffness_ratio_in_it(gradients):
    """Hard contact: the box moves only once the command closes the gap, then it shares the
    push with the pusher's spring: d y_b'/d u_y = k_a / (k_a + m / h^2)."""
    params = preset("box")
    u, value, slope = curve(gradients, "analytic", rho=smoothing.HARD_RHO)
    ratio = params.k_a / (params.k_a + params.mass / params.h**2)
    before, after = u < smoothing.GAP - 1e-3, u > smoothing.GAP + 1e-3
    np.testing.assert_allclose(slope[before], 0.0, atol=1e-3)
    np.testing.assert_allclose(slope[after], ratio, rtol=1e-3)
    np.testing.assert_allclose(value[after], ratio * (u[after] - smoothing.GAP), atol=1e-4)


def test_large_rho_pushes_from_a_distance(gradients):
    u, value, slope = curve(gradients, "analytic", rho=1e-3)
    before = u < smoothing.GAP - 1e-3
    assert np.all(slope[before] > 1e-3) and np.all(value[before] > 0)


def test_randomized_smoothing_spreads_the_gradient_ahead_of_contact(gradients):
    u, _, first = curve(gradients, "first order", sigma=2e-3)
    _, _, hard = curve(gradients, "analytic", rho=smoothing.HARD_RHO)
    just_before = (u < smoothing.GAP) & (u > smoothing.GAP - 3e-3)
    assert np.all(first[just_before] > hard[just_before] + 1e-3)


def test_estimators_agree_and_their_variance_falls_with_samples(variances):
    for state in smoothing.VARIANCE_STATES:
        rows = {(r["estimator"], r["samples"]): r for r in variances if r["state"] == state}
        for estimator in ("first order", "zeroth order"):
            assert rows[(estimator, 128)]["variance"] < rows[(estimator, 8)]["variance"]
        first, zeroth = rows[("first order", 128)], rows[("zeroth order", 128)]
        spread = np.sqrt((first["variance"] + zeroth["variance"]) / TINY["repeats"])  # std error of the difference
        assert abs(first["mean"] - zeroth["mean"]) < 4 * spread + 1e-6


def test_plot_writes_the_png(tmp_path, gradients, variances):
    import matplotlib

    matplotlib.use("Agg")
    path = smoothing.plot(tmp_path, gradients, variances)
    assert path.is_file() and path.stat().st_size > 10_000


def test_smoothing_subcommand_parses():
    from logpush_env.cli import build_parser

    args = build_parser("smoothing").parse_args(["smoothing", "--quick", "--out", "x"])
    assert args.quick and args.out == "x" and args.func.__name__ == "run_smoothing"
