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
from logpush_env.rendering import Renderer, block_pose, draw_trajectory  # noqa: E402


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
    for k, row in enumerate(summary):
        color, x, y = f"C{k % 10}", total_compute_s(row), row["success_rate"]
        low, high = row.get("success_low"), row.get("success_high")
        yerr = [[y - low], [high - y]] if low is not None and high is not None else None
        marker = "s" if row["planning_s_per_task"] is not None else "o"
        ax.errorbar(x, y, yerr=yerr, fmt=marker, color=color, ms=7, capsize=3, label=row["method"])
        if row["method"] in curves:
            ax.plot(*curves[row["method"]], color=color, lw=1.2, alpha=0.7)
    ax.set_xscale("log")
    ax.set_xlabel("CPU seconds: training (+ demonstrations) + planning or inference on the test tasks")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"{preset}: test success (markers: squares planners, circles learners; 95% CI)\n"
                 "lines: validation success during training against its wall time", fontsize=9)


def plot_all(out: Path, preset: str, summary, results, sweep_rows, trajectories, base_rho, curves=None) -> dict:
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
        ax.set_xticks(range(1, len(names) + 1), names, rotation=30, ha="right", fontsize=8)
    fig.suptitle(f"{preset}: final errors at rho = {base_rho:g}")
    files["final_errors"] = _save(fig, out / "final_errors.png")

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name in names:
        points = sorted((r["exec_rho"], r["success_rate"]) for r in sweep_rows if r["method"] == name)
        ax.plot(*zip(*points), marker="o", label=name)
    ax.set_xscale("log")
    ax.set_xlabel("execution rho (N m)")
    ax.set_ylabel("success rate")
    ax.axvline(base_rho, color="k", lw=0.5, ls=":")
    ax.legend(fontsize=7)
    ax.set_title(f"{preset}: planned / trained at rho = {base_rho:g}")
    files["rho_sweep"] = _save(fig, out / "rho_sweep.png")

    rl = [row for row in summary if row["planning_s_per_task"] is None]
    pair = ["planner MPC"] + ([max(rl, key=lambda r: r["success_rate"])["method"]] if rl else [])
    pair = [p for p in pair if p in trajectories]
    if pair:  # nothing to draw when no controller ran
        files.update(side_by_side(out, params, [(name, trajectories[name]) for name in pair]))
    return files


def side_by_side(out: Path, params, runs) -> dict:
    """The same task by several controllers: trajectories (PNG) and an animation (GIF);
    ``runs`` = [(name, states (T+1, nq)), ...]."""
    goal = np.asarray(default_goal(params))
    fig, axes = plt.subplots(1, len(runs), figsize=(4.5 * len(runs), 4.5), squeeze=False)
    for ax, (name, states) in zip(axes[0], runs):
        draw_trajectory(ax, params, states, goal=goal, title=f"{name}: {len(states) - 1} steps")
    files = {"side_by_side": _save(fig, out / "side_by_side.png")}
    renderer = Renderer(256)
    frames = []
    for t in range(max(len(states) for _, states in runs)):
        tiles = []
        for _, states in runs:
            q = states[min(t, len(states) - 1)]
            tiles.append(renderer.render(params, block_pose(params, q), q[:2], goal))
        frames.append(np.concatenate(tiles, axis=1))
    files["side_by_side_gif"] = write_gif(frames, out / "side_by_side.gif")
    return files


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
