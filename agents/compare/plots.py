"""The comparison's pictures: success against compute, final errors, one task side by
side (PNG and GIF) and the rho sweep."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from logpush_env.animation import write_gif  # noqa: E402
from logpush_env.functional import default_goal  # noqa: E402
from logpush_env.params import preset as preset_params  # noqa: E402
from logpush_env.raster import render_frames  # noqa: E402
from logpush_env.rendering import draw_trajectory  # noqa: E402

from .style import display_name, style  # noqa: E402

GRID_COLUMNS = 4  # panels per row of the side-by-side picture
GIF_TILE = 160  # px, one method's tile in the side-by-side GIF


def total_compute_s(row: dict) -> float:
    """CPU seconds behind a method's test results: training (and the demonstrations' planning,
    for imitation) plus planning or inference over the test episodes."""
    test = row.get("test_compute_s")
    if test is None:  # a run written before the column: per-task and per-step figures
        per_step = 1e-6 * (row["inference_us_per_step"] or 0.0) * (row["steps_to_success_mean"] or 300)
        test = row["planning_s_per_task"] if row["planning_s_per_task"] is not None else per_step
    return (row["training_s"] or 0.0) + test


def plot_success_vs_compute(ax, preset: str, summary, curves) -> None:
    """Test success (95% interval) against ``total_compute_s`` per method, and for learners
    in ``curves`` (method -> (training wall times in s, validation success rates)) their
    success during training."""
    for row in summary:
        look, x, y = style(row["method"]), total_compute_s(row), row["success_rate"]
        low, high = row.get("success_low"), row.get("success_high")
        yerr = [[y - low], [high - y]] if low is not None and high is not None else None
        ax.errorbar(x, y, yerr=yerr, fmt=look["marker"], color=look["color"], ms=7, capsize=3,
                    label=display_name(row["method"]))
        if row["method"] in curves:
            ax.plot(*curves[row["method"]], color=look["color"], lw=1.2, alpha=0.7)
    ax.set_xscale("log")
    ax.set_xlabel("CPU seconds: training (+ demonstrations) + planning or inference on the test tasks")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"{preset}: test success (squares and diamonds: planners; 95% CI)\n"
                 "lines: validation success during training against its wall time", fontsize=9)


def plot_all(out: Path, preset: str, summary, results, sweep_rows, trajectories, base_rho, curves=None,
             world: str = "logpush") -> dict:
    """Every figure of a comparison (``world`` gym-pusht: the side-by-side from gym-pusht's own frames)."""
    params = preset_params(preset)
    files = {}
    fig, ax = plt.subplots(figsize=(8, 5))
    plot_success_vs_compute(ax, preset, summary, curves or {})
    files["success_vs_compute"] = _save(fig, out / "success_vs_compute.png")

    names = [row["method"] for row in summary]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    at_base = [[r for r in results if r["method"] == n and r["exec_rho"] == base_rho] for n in names]
    axes[0].boxplot([[1e3 * r["final_pos_error_m"] for r in rows] for rows in at_base])
    axes[0].set_ylabel("final position error (mm)")
    axes[0].set_yscale("log")
    axes[1].boxplot([[np.degrees(r["final_angle_error_rad"]) for r in rows] for rows in at_base])
    axes[1].set_ylabel("final angle error (deg)")
    for ax in axes:
        ax.set_xticks(range(1, len(names) + 1), [display_name(n) for n in names], rotation=30, ha="right", fontsize=8)
    fig.suptitle(f"{preset}: final errors at rho = {base_rho:g}")
    files["final_errors"] = _save(fig, out / "final_errors.png")

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name in names:
        points = sorted((r["exec_rho"], r["success_rate"]) for r in sweep_rows if r["method"] == name)
        ax.plot(*zip(*points), label=display_name(name), **style(name))
    ax.set_xscale("log")
    ax.set_xlabel("execution rho (N m)")
    ax.set_ylabel("success rate")
    ax.axvline(base_rho, color="k", lw=0.5, ls=":")
    ax.legend(fontsize=7)
    ax.set_title(f"{preset}: planned / trained at rho = {base_rho:g}")
    files["rho_sweep"] = _save(fig, out / "rho_sweep.png")

    first = {}  # each method's first task: (seed, success, steps), from its first result row at base rho
    for r in results:
        if r["exec_rho"] == base_rho and r["method"] not in first:
            first[r["method"]] = r
    runs = [(f"{display_name(n)}: {'success' if first[n]['success'] else 'fail'} in {first[n]['steps']} steps",
             trajectories[n]) for n in names if n in trajectories and n in first]
    if runs:  # nothing to draw when no controller ran
        files.update(side_by_side(out, params, runs) if world == "logpush" else side_by_side_in_world(out, runs))
    return files


def failures(out: Path, params, results, base_rho: float, examples: dict) -> dict:
    """What each method's failures have in common: ``failure_coverage.png``, per method the
    histogram of its failed episodes' best coverage (at ``base_rho``), and ``failures.png``,
    the trajectories of up to three failed episodes per method (``examples``: method ->
    [(seed, states (T+1, nq))]); methods without failures are left out."""
    names = [n for n in dict.fromkeys(r["method"] for r in results)
             if any(not r["success"] for r in results if r["method"] == n and r["exec_rho"] == base_rho)]
    files = {}
    if not names:
        return files
    cols = min(GRID_COLUMNS, len(names))
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.8 * rows), squeeze=False, layout="constrained")
    for ax in axes.flat[len(names):]:
        ax.set_axis_off()
    for ax, name in zip(axes.flat, names):
        failed = [r["max_coverage"] for r in results if r["method"] == name and r["exec_rho"] == base_rho
                  and not r["success"] and r["max_coverage"] is not None]  # older results kept no max coverage
        total = sum(1 for r in results if r["method"] == name and r["exec_rho"] == base_rho)
        ax.hist(failed, bins=np.linspace(0.0, 0.95, 20), color=style(name)["color"])
        ax.set_title(panel_title(f"{display_name(name)}: {len(failed)} of {total} failed"), fontsize=8)
        ax.set_xlabel("best coverage of a failed episode", fontsize=7)
    files["failure_coverage"] = _save(fig, out / "failure_coverage.png")
    shown = [(panel_title(f"{display_name(n)}: episode {seed} failed"), states) for n in names
             for seed, states in examples.get(n, [])[:3]]
    if shown:
        goal = np.asarray(default_goal(params))
        cols = 3
        rows = -(-len(shown) // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.6 * rows), squeeze=False, layout="constrained")
        for ax in axes.flat[len(shown):]:
            ax.set_axis_off()
        for ax, (title, states) in zip(axes.flat, shown):
            draw_trajectory(ax, params, states, goal=goal, title=title)
            ax.title.set_fontsize(8)
        files["failures"] = _save(fig, out / "failures.png")
    return files


def side_by_side(out: Path, params, runs) -> dict:
    """The same task by several controllers, one panel each in a grid of GRID_COLUMNS:
    trajectories (PNG) and an animation that plays them in step (GIF);
    ``runs`` = [(title, states (T+1, nq)), ...]."""
    goal = np.asarray(default_goal(params))
    cols = min(GRID_COLUMNS, len(runs))
    rows = -(-len(runs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.8 * rows), squeeze=False)
    for ax in axes.flat[len(runs):]:
        ax.set_axis_off()
    for ax, (title, states) in zip(axes.flat, runs):
        draw_trajectory(ax, params, states, goal=goal, title=panel_title(title))
        ax.title.set_fontsize(9)
    files = {"side_by_side": _save(fig, out / "side_by_side.png")}
    length = max(len(states) for _, states in runs)
    # every method's frames at once from the JAX rasterizer, each held at its last state
    videos = [render_frames(params, np.vstack([s, np.repeat(s[-1:], length - len(s), 0)]), goal, GIF_TILE)
              for _, s in runs]
    files["side_by_side_gif"] = grid_gif(videos, rows, cols, out / "side_by_side.gif")
    return files


def side_by_side_in_world(out: Path, runs) -> dict:
    """``side_by_side`` drawn by gym-pusht itself: each panel its own frame of the episode's
    last state (PNG), and the episodes played in step from its frames (GIF)."""
    from logpush_env.gym_pusht import world_frames

    cols = min(GRID_COLUMNS, len(runs))
    rows = -(-len(runs) // cols)
    length = max(len(states) for _, states in runs)
    videos = [world_frames(np.vstack([s, np.repeat(s[-1:], length - len(s), 0)]), GIF_TILE) for _, s in runs]
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.4 * rows), squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, (title, _), video in zip(axes.flat, runs, videos):
        ax.imshow(video[-1])
        ax.set_title(panel_title(title), fontsize=8)
    files = {"side_by_side": _save(fig, out / "side_by_side.png")}
    files["side_by_side_gif"] = grid_gif(videos, rows, cols, out / "side_by_side.gif")
    return files


def panel_title(title: str, width: int = 34) -> str:
    """A grid panel's "method: outcome" title, the outcome on a line of its own when it is long."""
    return title.replace(": ", ":\n", 1) if len(title) > width else title


def grid_gif(videos, rows: int, cols: int, path: Path) -> Path:
    """A GIF of equally long videos (T, h, w, 3) tiled in ``rows`` x ``cols`` (empty tiles white)."""
    videos = list(videos) + [np.full_like(videos[0], 255)] * (rows * cols - len(videos))
    frames = [np.concatenate([np.concatenate([v[t] for v in videos[r * cols:(r + 1) * cols]], axis=1)
                              for r in range(rows)], axis=0) for t in range(len(videos[0]))]
    return write_gif(frames, path)


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
