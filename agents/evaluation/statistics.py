"""Interval estimates over training seeds (Agarwal et al., NeurIPS 2021), with ``rliable``'s metrics.

Scores are matrices (n_runs, n_tasks): here one row per training seed and one column per
preset, each entry the seed's success rate on the preset's test suite (in [0, 1]).  The IQM
is the 25% trimmed mean over all entries (with 5 runs: the mean of the middle 3); the 95%
intervals are percentile intervals of a bootstrap stratified over tasks (runs resampled
with replacement within each column).  A planner, which has no seeds, gets the mean over
tasks with a bootstrap interval over tasks: pass its per-task successes as (n_tasks, 1).

The bootstrap is our own: ``rliable.library`` 1.2 passes ``random_state`` to ``arch``'s
bootstrap, which arch 8 no longer accepts (and arch 7 does not import with pandas 3).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from rliable import metrics
from scipy.stats import trim_mean

REPS = 2000  # bootstrap replications
CONFIDENCE = 0.95
METRICS = {"iqm": metrics.aggregate_iqm, "mean": metrics.aggregate_mean}
# the same metrics of each matrix in a stack (reps, n_runs, n_tasks), in one call
STACKED = {"iqm": lambda s: trim_mean(s.reshape(len(s), -1), 0.25, axis=1),
           "mean": lambda s: s.reshape(len(s), -1).mean(axis=1)}


def _matrix(name: str, scores) -> np.ndarray:
    array = np.asarray(scores, dtype=float)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.size == 0 or not np.all(np.isfinite(array)):
        raise ValueError(f"scores of {name!r} must be a non-empty finite (n_runs, n_tasks) array, got {scores!r}")
    return array


def stratified_bootstrap(func, matrices, reps: int = REPS, seed: int = 0) -> np.ndarray:
    """``func(*resampled)`` for ``reps`` resamples of ``matrices`` (each (n_runs, n_tasks)),
    each resampled independently with its runs drawn with replacement within each task.
    Returns (reps, ...) of func's values."""
    rng = np.random.default_rng(seed)
    return np.asarray([func(*(_resample(m, rng) for m in matrices)) for _ in range(int(reps))])


def _resample(m: np.ndarray, rng, reps: int | None = None) -> np.ndarray:
    """``m`` (n_runs, n_tasks) with its runs drawn with replacement within each task; with
    ``reps``, a stack (reps, n_runs, n_tasks) of such draws (the same draws as ``reps``
    calls without it)."""
    shape = m.shape if reps is None else (int(reps), *m.shape)
    return m[rng.integers(0, m.shape[0], shape), np.arange(m.shape[1])]


def _interval(samples: np.ndarray) -> np.ndarray:
    """The percentile interval (2, ...) of bootstrap samples (reps, ...)."""
    tail = 100 * (1 - CONFIDENCE) / 2
    return np.percentile(samples, [tail, 100 - tail], axis=0)


def interval_estimates(scores: dict, reps: int = REPS, seed: int = 0) -> dict:
    """For each name -> scores (n_runs, n_tasks) (or (n_runs,)): ``{"iqm", "iqm_ci",
    "mean", "mean_ci", "n_runs"}``, the intervals ``[low, high]`` at 95%."""
    out = {}
    for name, raw in scores.items():
        m = _matrix(name, raw)
        stack = _resample(m, np.random.default_rng(seed), reps)  # stratified_bootstrap's draws, at once
        out[name] = {"n_runs": int(m.shape[0])}
        for key, func in METRICS.items():
            out[name][key] = float(func(m))
            out[name][f"{key}_ci"] = _interval(STACKED[key](stack)).tolist()
    return out


def probability_of_improvement(x, y, reps: int = REPS, seed: int = 0) -> dict:
    """P(X > Y) (ties count one half), X and Y runs (n_runs, n_tasks) of two methods on the
    same tasks, averaged over tasks, with its 95% interval: ``{"probability", "ci"}``."""
    x, y = _matrix("x", x), _matrix("y", y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x and y must have the same tasks (columns), got shapes {x.shape} and {y.shape}")
    samples = stratified_bootstrap(metrics.probability_of_improvement, [x, y], reps, seed)
    return {"probability": float(metrics.probability_of_improvement(x, y)), "ci": _interval(samples).tolist()}


def format_interval(point: float, ci) -> str:
    """``"0.95 [0.90, 1.00]"``."""
    return f"{point:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]"


def plot_performance_profiles(scores: dict, path, reps: int = 2000, title: str | None = None) -> Path:
    """The fraction of runs with score > tau against tau in [0, 1], with 95% bands, one curve
    per name -> scores (n_runs, n_tasks); written as a PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .figures import save_figure

    taus = np.linspace(0.0, 1.0, 101)

    def profile(m):
        return (m.ravel()[:, None] > taus).mean(axis=0)

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, raw in scores.items():
        m = _matrix(name, raw)
        low, high = _interval(stratified_bootstrap(profile, [m], reps))
        line, = ax.plot(taus, profile(m), label=f"{name} ({m.shape[0]} runs)")
        ax.fill_between(taus, low, high, color=line.get_color(), alpha=0.15)
    ax.set(xlabel=r"test success rate $\tau$", ylabel=r"fraction of runs with success > $\tau$", ylim=(0, 1.02),
           xlim=(0, 1), title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path, dpi=120)
