"""The paper's experiments (Figs. 4-7): convergence across rho schedules on rotation-free
push-T, and push-T with rotation (a straight push, and a task that needs the T turned
and pushed from both sides).  Writes PNGs, a GIF per task and a JSON summary."""
from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np

import logpush_env  # noqa: F401  (registers the ids)
from logpush_env.functional import default_goal
from logpush_env.animation import write_gif
from logpush_env.rendering import Renderer, block_pose, draw_trajectory
from logpush_env.scripted import push_start

from .evaluation import replay
from .plan import plan

SLOW_SCHEDULE = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4)
FAST_SCHEDULE = (1e-3, 1e-4)  # the paper's best
PAPER_ITERATIONS = dict(max_iter=500, max_iter_later=1000)  # the paper: 500 in the first round, then 1000


def norot_start(params) -> np.ndarray:
    """Rotation-free push-T start: block down and right of the goal, pusher far to its left."""
    return np.array([-0.25, -0.3, 0.15, -0.15])


def straight_start(params) -> np.ndarray:
    """A task that needs one straight push (Fig. 6): the T behind the goal along its
    own axis, turned 0.15 rad from the goal angle, the pusher behind its stem."""
    angle = default_goal(params)[2] + 0.15
    return push_start(params, angle=float(angle), block=(0.12, -0.12), standoff=0.03)


def two_sided_start(params) -> np.ndarray:
    """A task that needs the T turned by 2 rad and pushed from both sides (Fig. 7)."""
    return np.array([0.25, -0.25, -0.08, 0.1, float(default_goal(params)[2]) + 2.0])


def _figure(fig, path):
    fig.savefig(path, dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)


def save_gif(params, states, goal, path, fps: int = 10) -> None:
    """An animation of ``states`` (T+1, nq) with the goal outline."""
    renderer = Renderer(256)
    write_gif([renderer.render(params, block_pose(params, q), q[:2], goal) for q in states], path, fps)


def summarize(result, episode) -> dict:
    """The numbers of one planned-and-replayed task."""
    return {
        "status": result.status,
        "success": result.success,
        "iterations": result.iterations,
        "wall_time_s": round(result.wall_time_s, 3),
        "rounds": [
            {"rho": r.rho, "iterations": r.iterations, "cost": r.cost, "violation": r.violation, "time_s": round(r.time_s, 3), "status": r.status}
            for r in result.rounds
        ],
        "coverage": episode.info["coverage"],
        "pos_error_mm": 1e3 * episode.info["pos_error"],
        "angle_error_deg": math.degrees(episode.info["angle_error"]),
        "replay_steps": episode.steps,
    }


def plot_convergence(results: dict, path) -> None:
    """Cost and constraint violation against cumulative IPOPT iteration, rounds marked (Figs. 4-5)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for label, result in results.items():
        offset, color = 0, axes[0]._get_lines.get_next_color()
        for i, r in enumerate(result.rounds):
            its = offset + np.arange(len(r.history["cost"]))
            axes[0].semilogy(its, r.history["cost"], color=color, label=label if i == 0 else None)
            axes[1].semilogy(its, r.history["violation"], color=color)
            for ax in axes:
                ax.axvline(offset, color=color, lw=0.5, ls=":")
            offset += max(len(r.history["cost"]), 1)
    axes[0].set_ylabel("cost")
    axes[1].set_ylabel("constraint violation (m)")
    axes[1].set_xlabel("IPOPT iteration (all rounds; dotted: a new rho)")
    axes[0].legend()
    _figure(fig, path)


def run_task(env_id, start, out: Path, name: str, **options):
    """Plan, replay in the env, and draw one task; returns (result, episode)."""
    import matplotlib.pyplot as plt

    env = gym.make(env_id)
    params = env.unwrapped.params
    goal = np.asarray(default_goal(params))
    result = plan(env, start, goal, **options)
    episode = replay(env, start, goal, result.actions)
    fig, axes = plt.subplots(1, 2, figsize=(8, 4))
    draw_trajectory(axes[0], params, result.states, goal, title=f"{name}: plan ({result.status})")
    draw_trajectory(axes[1], params, episode.states, goal, title=f"replayed: coverage {episode.info['coverage']:.3f}")
    _figure(fig, out / f"{name}.png")
    save_gif(params, episode.states, goal, out / f"{name}.gif")
    env.close()
    return result, episode


def run_all(out, horizon: int = 60, rotation_horizon: int = 80) -> dict:
    """All experiments into the folder ``out``; returns the summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary, convergence = {}, {}
    norot = gym.make("logpush_env/PushTNoRot-v0").unwrapped.params
    for label, schedule in (("slow", SLOW_SCHEDULE), ("fast", FAST_SCHEDULE)):
        result, episode = run_task(
            "logpush_env/PushTNoRot-v0", norot_start(norot), out, f"norot_{label}", horizon=horizon, schedule=schedule, **PAPER_ITERATIONS
        )
        convergence[f"{label} {schedule}"] = result
        summary[f"norot_{label}"] = summarize(result, episode)
    plot_convergence(convergence, out / "norot_convergence.png")
    pusht = gym.make("logpush_env/PushT-v0").unwrapped.params
    for name, start in (("rotation_straight", straight_start(pusht)), ("rotation_two_sided", two_sided_start(pusht))):
        result, episode = run_task("logpush_env/PushT-v0", start, out, name, horizon=rotation_horizon, **PAPER_ITERATIONS)
        summary[name] = summarize(result, episode)
    return summary
