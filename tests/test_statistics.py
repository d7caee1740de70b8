"""Interval estimates over seeds against hand computations on fixed tables."""
import numpy as np
import pytest
from PIL import Image
from scipy.stats import trim_mean

from agents.evaluation.statistics import (
    METRICS,
    format_interval,
    interval_estimates,
    plot_performance_profiles,
    probability_of_improvement,
    stratified_bootstrap,
)

PER_SEED = [0.24, 1.0, 0.65, 0.9, 0.8]  # a fixed table: test success rate of 5 seeds


def test_iqm_and_mean_match_a_hand_computation():
    est = interval_estimates({"ppo": PER_SEED}, reps=4000)["ppo"]
    assert est["n_runs"] == 5
    assert est["iqm"] == pytest.approx(trim_mean(PER_SEED, 0.25))
    assert est["iqm"] == pytest.approx((0.65 + 0.8 + 0.9) / 3)  # the middle three of five
    assert est["mean"] == pytest.approx(np.mean(PER_SEED))
    # the percentile interval of a plain bootstrap over seeds (one task: stratification is moot)
    rng = np.random.default_rng(123)
    means = np.array(PER_SEED)[rng.integers(0, 5, (20000, 5))].mean(axis=1)
    assert est["mean_ci"] == pytest.approx(np.percentile(means, [2.5, 97.5]), abs=0.03)
    for key in ("iqm", "mean"):
        low, high = est[f"{key}_ci"]
        assert min(PER_SEED) <= low <= est[key] <= high <= max(PER_SEED)


def test_bootstrap_resamples_runs_within_each_task():
    scores = np.array([[0.1, 10.0], [0.2, 20.0], [0.3, 30.0], [0.4, 40.0]])
    resampled = stratified_bootstrap(lambda m: m, [scores], reps=50, seed=1)
    assert resampled.shape == (50, 4, 2)
    assert set(resampled[:, :, 0].ravel()) <= set(scores[:, 0])
    assert set(resampled[:, :, 1].ravel()) <= set(scores[:, 1])
    assert len(set(resampled[:, :, 0].ravel())) > 1  # runs are drawn with replacement, not copied


def test_intervals_are_those_of_the_bootstrap_of_rliables_metrics():
    """The stacked metrics over all replications at once give the intervals of
    ``stratified_bootstrap`` applied to rliable's own metric functions."""
    scores = np.random.default_rng(4).uniform(0, 1, (6, 3))
    est = interval_estimates({"x": scores}, reps=300, seed=7)["x"]
    for key, func in METRICS.items():
        samples = stratified_bootstrap(func, [scores], reps=300, seed=7)
        np.testing.assert_allclose(est[f"{key}_ci"], np.percentile(samples, [2.5, 97.5]), rtol=1e-12)
        assert est[key] == pytest.approx(func(scores))


def test_probability_of_improvement_counts_pairs():
    x, y = [0.9, 1.0, 0.8], [0.5, 0.9, 0.7]
    # pairs with x > y, ties one half: 0.9 beats 0.5, 0.7 and ties 0.9; 1.0 beats all; 0.8 beats 0.5, 0.7
    hand = (2.5 + 3 + 2) / 9
    forward = probability_of_improvement(x, y, reps=500)
    assert forward["probability"] == pytest.approx(hand)
    assert probability_of_improvement(y, x, reps=500)["probability"] == pytest.approx(1 - hand)
    assert 0.0 <= forward["ci"][0] <= hand <= forward["ci"][1] <= 1.0
    assert probability_of_improvement(x, x, reps=10)["probability"] == 0.5


def test_performance_profile_png(tmp_path):
    path = plot_performance_profiles({"none": PER_SEED, "curriculum": [0.0, 0.99, 0.3]}, tmp_path / "p.png", reps=50)
    with Image.open(path) as image:
        assert image.format == "PNG"
    assert format_interval(0.7, [0.3, 0.96666]) == "0.70 [0.30, 0.97]"


@pytest.mark.parametrize("bad", [[], [0.5, float("nan")], [[[0.5]]]])
def test_bad_scores_are_refused(bad):
    with pytest.raises(ValueError, match="'ppo'"):
        interval_estimates({"ppo": bad})


def test_probability_of_improvement_needs_the_same_tasks():
    with pytest.raises(ValueError, match=r"\(2, 1\) and \(2, 2\)"):
        probability_of_improvement([0.1, 0.2], [[0.1, 0.2], [0.3, 0.4]])
