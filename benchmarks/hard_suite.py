"""The hard suite (``hard/<split>``, ``logpush_env.hard_tasks``): its picture, and a planner
run as MPC on its first tasks with the share solved per kind.

    python benchmarks/hard_suite.py --figure docs/hard_tasks.png
    python benchmarks/hard_suite.py --planner ilqr --suite hard/validation --tasks 6 [--max-steps 300]

The picture shows the first task of each kind of ``hard/test``: the world (grey), the start
(block and pusher), the goal (dashed) and the block's straight path from start to goal
(its centre, dotted).  The planner run prints one row per task (kind, success, coverage,
steps, planning seconds) and the share solved per kind.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import logpush_env  # noqa: F401  (registers the ids)
from agents.evaluation.suites import get_suite
from logpush_env import hard_tasks as H


def figure(path: str, suite: str = "hard/test") -> None:
    """Save the first task of each kind of ``suite``, side by side, to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from logpush_env.rendering import draw_scene

    seeds = get_suite(suite).seeds
    fig, axes = plt.subplots(1, len(H.KINDS), figsize=(4 * len(H.KINDS), 4.3))
    for ax, kind in zip(axes, H.KINDS):
        task = H.make_task(next(s for s in seeds if H.kind_of(s) == kind))
        draw_scene(ax, task.params, task.q0[2:], task.q0[:2], task.goal, title=f"{kind} (seed {task.seed})")
        ax.plot([task.q0[2], task.goal[0]], [task.q0[3], task.goal[1]], ":", color="k", lw=1)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    print(f"wrote {path}")


def run(planner: str, suite: str, n_tasks: int, max_steps: int) -> list:
    """``planner`` as MPC (``planners.make_controller``) on the first ``n_tasks`` of ``suite``:
    a row per task (seed, kind, success, coverage, steps, planning s, wall s)."""
    import gymnasium as gym

    from planners.evaluation import controller_task, planner_controller

    chosen = get_suite(suite, n_tasks)
    env = gym.make(chosen.env_id)
    rows = []
    for seed in chosen.seeds:
        env.reset(seed=seed)
        start = time.perf_counter()
        result = controller_task(env, planner_controller(env, planner), seed, max_steps)
        rows.append(dict(seed=seed, kind=H.kind_of(seed), **result, wall_s=time.perf_counter() - start))
        r = rows[-1]
        print(f"{seed} {r['kind']:8s} success {r['success']!s:5s} coverage {r['coverage']:.3f} steps {r['steps']:3d} "
              f"planning {r['plan_time_s']:.1f} s, wall {r['wall_s']:.1f} s", flush=True)
    for kind in H.KINDS:
        of_kind = [r["success"] for r in rows if r["kind"] == kind]
        if of_kind:
            print(f"{kind}: {sum(of_kind)} of {len(of_kind)} solved")
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--figure", help="save the picture of one task per kind to this PNG")
    parser.add_argument("--planner", choices=("ilqr", "mppi", "ipopt"), help="run this planner as MPC")
    parser.add_argument("--suite", default="hard/validation")
    parser.add_argument("--tasks", type=int, default=6)
    parser.add_argument("--max-steps", type=int, default=300)
    args = parser.parse_args(argv)
    if args.figure:
        figure(args.figure)
    if args.planner:
        run(args.planner, args.suite, args.tasks, args.max_steps)
    if not (args.figure or args.planner):
        parser.error("nothing to do: pass --figure and/or --planner")


if __name__ == "__main__":
    main()
