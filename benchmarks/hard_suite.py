"""The hard suite (``hard/<split>``, ``logpush_env.hard_tasks``): its picture, and a planner
run as MPC on its first tasks with the share solved per kind.

    python benchmarks/hard_suite.py --figure docs/hard_tasks.png
    python benchmarks/hard_suite.py --planner ilqr --suite hard/validation --tasks 6 [--max-steps 300] [--seeds S ...]
    python benchmarks/hard_suite.py --planner ilqr --waypoints --seeds 2000000 2000001 2000002
    python benchmarks/hard_suite.py --planner global ilqr --suite hard/test --tasks 9
    python benchmarks/hard_suite.py --planner global --suite hard/validation --tasks 18 --local-steps 0 --attempts 1
    python benchmarks/hard_suite.py --planner ilqr mppi global --suite hard/test --tasks 18 --csv docs/hard/planners.csv
    python benchmarks/hard_suite.py --search-only --rho-smooth 1e-2 1e-3 1e-4 --seeds 1000001 1000002

The picture shows the first task of each kind of ``hard/test``: the world (grey), the start
(block and pusher), the goal (dashed) and the block's straight path from start to goal
(its centre, dotted).  The planner run prints one row per task (kind, success, coverage,
steps, planning seconds) and the share solved per kind.  ``--waypoints`` runs the planner
through a hand-placed intermediate goal per kind first (``waypoint``), then to the task's
goal, in one budget of ``--max-steps``: a way to show that a task is solvable.  Several
planners run on the same tasks one after the other; the global planner's rows split its
planning into the search's and the tracking's seconds (compiles left out: one step of each
kind's first task runs before the clock).  ``--local-steps`` and ``--attempts`` set the global
planner's local MPC first and its attempts simulated before acting (0 and 1: the RRT alone,
closed loop).  ``--search-only`` runs the global planner's search alone (no env)
at each ``--rho-smooth``: solved, coverage, path steps, extensions, seconds.  ``--csv``
appends each planner run's rows to a CSV (planner, seed, kind, success, coverage, steps,
planning s, search s, wall s), replacing that planner's earlier rows of the same tasks: the
stored results that ``logpush report`` tabulates beside the learners'
(docs/environment_contact.md).
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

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


def run(planner: str, seeds, max_steps: int, options: dict | None = None) -> list:
    """``planner`` as MPC (``planners.make_controller``, with ``options``) on the hard tasks
    ``seeds``: a row per task (seed, kind, success, coverage, steps, planning s, of it the
    global planner's search s, wall s).  One step of each kind's first task runs first, so
    that the times leave the compiles out."""
    import gymnasium as gym

    from logpush_env.registration import HARD_ID
    from planners.evaluation import controller_task, planner_controller

    warm = {"extensions": 1, "attempts": 1} if planner == "global" else {}
    env = gym.make(HARD_ID)
    rows = []
    print(f"{planner} {options or ''}")
    for kind in sorted({H.kind_of(s) for s in seeds}):  # compile each kind's functions before the clock runs
        first = next(s for s in seeds if H.kind_of(s) == kind)
        controller_task(env, planner_controller(env, planner, dict(options or {}, **warm)), first, 1)
    for seed in seeds:
        env.reset(seed=seed)
        start = time.perf_counter()
        controller = planner_controller(env, planner, options)
        result = controller_task(env, controller, seed, max_steps)
        found = getattr(controller, "search_result", None)
        search_s = found.wall_time_s if found else None
        rows.append(dict(seed=seed, kind=H.kind_of(seed), **result, search_s=search_s, wall_s=time.perf_counter() - start))
        r = rows[-1]
        tries = f"{controller.attempts_made} attempts simulated, " if getattr(controller, "attempts_made", 0) else ""
        split = (f" ({tries}search {search_s:.1f} s, {found.extensions} extensions, reached {found.coverage:.2f}; tracking "
                 f"{r['plan_time_s'] - search_s:.1f} s)" if found else "")
        print(f"{seed} {r['kind']:8s} success {r['success']!s:5s} coverage {r['coverage']:.3f} steps {r['steps']:3d} "
              f"planning {r['plan_time_s']:.1f} s{split}, wall {r['wall_s']:.1f} s", flush=True)
    for kind in H.KINDS:
        of_kind = [r["success"] for r in rows if r["kind"] == kind]
        if of_kind:
            print(f"{planner} {kind}: {sum(of_kind)} of {len(of_kind)} solved")
    print(f"{planner}: {sum(r['success'] for r in rows)} of {len(rows)} solved, median planning "
          f"{np.median([r['plan_time_s'] for r in rows]):.1f} s")
    return rows


CSV_FIELDS = ("planner", "seed", "kind", "success", "coverage", "steps", "plan_time_s", "search_s", "wall_s")


def store(path, planner: str, rows) -> None:
    """Write ``rows`` of ``planner`` into the CSV at ``path``, keeping its other rows (those of
    other planners, or of other tasks)."""
    path = Path(path)
    kept = []
    if path.is_file():
        with path.open(newline="") as f:
            kept = [r for r in csv.DictReader(f)
                    if not (r["planner"] == planner and int(r["seed"]) in {int(x["seed"]) for x in rows})]
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, CSV_FIELDS)
        writer.writeheader()
        writer.writerows(kept)
        writer.writerows({"planner": planner, **{k: r.get(k) for k in CSV_FIELDS[1:]}} for r in rows)


def search_only(seeds, rhos, options: dict | None = None) -> list:
    """The global planner's search (``options``) alone on the hard tasks ``seeds`` at each
    rho_smooth of ``rhos`` (None: the default): a row per (rho, task)."""
    from planners.global_rrt import GlobalOptions, search
    from planners.plan import target_goal

    rows, base = [], GlobalOptions(**(options or {}))
    for rho in rhos:
        rho = rho or base.rho_smooth
        for seed in seeds:
            task = H.make_task(seed)
            goal = target_goal(task.params, task.q0, task.goal)
            found = search(task.params, task.q0, goal, base.replace(rho_smooth=rho))
            rows.append(dict(rho=rho, seed=seed, kind=task.kind, solved=found.solved, coverage=found.coverage,
                             steps=len(found.controls), extensions=found.extensions, search_s=found.wall_time_s))
            print(f"rho_smooth {rho:g} {seed} {task.kind:8s} reached {found.solved!s:5s} coverage {found.coverage:.3f} "
                  f"path {len(found.controls)} steps, {found.extensions} extensions, {found.wall_time_s:.1f} s", flush=True)
    return rows


def waypoint(task) -> np.ndarray:
    """An intermediate goal (x, y, theta) for ``task``: above the pocket, stem aligned (slot);
    5 cm from the goal, away from its walls (wall); beside the obstacles, halfway (obstacle)."""
    goal = np.asarray(task.goal, float)
    if task.kind == "slot":
        return goal + np.array([0.0, 0.12, 0.0])
    if task.kind == "wall":
        return goal - 0.05 * np.sign([goal[0], goal[1], 0.0])
    middle = 0.5 * (task.q0[2:4] + goal[:2])
    along = goal[:2] - task.q0[2:4]
    side = np.array([-along[1], along[0]]) / np.linalg.norm(along)
    for sign in (1.0, -1.0):
        candidate = np.array([*(middle + sign * 0.2 * side), goal[2]])
        try:
            H.check_configuration(task.params, task.q0, candidate)
        except ValueError:
            continue
        if np.max(np.abs(candidate[:2])) < 0.3:
            return candidate
    raise ValueError(f"no free waypoint beside the obstacles for task {task.seed}")


def run_waypoints(planner: str, seed: int, max_steps: int, close=(0.02, 0.15)) -> dict:
    """``planner`` as MPC on hard task ``seed``: to ``waypoint(task)`` until within ``close``
    (m, rad) of it, then to the goal, at most ``max_steps`` steps in all; the final info."""
    import gymnasium as gym

    from planners.evaluation import planner_controller
    from logpush_env.registration import HARD_ID

    env = gym.make(HARD_ID, max_episode_steps=max_steps)
    env.reset(seed=seed)
    task, steps, start = env.unwrapped.task, 0, time.perf_counter()
    controller = planner_controller(env, planner)
    for goal, near in ((waypoint(task), close), (task.goal, None)):
        obs, info = env.reset(options={"reset_to_state": env.unwrapped.q, "goal": goal})
        controller.reset()
        while steps < max_steps:
            obs, _, terminated, _, info = env.step(controller.act(obs))
            steps += 1
            if terminated or (near is not None and info["pos_error"] < near[0] and info["angle_error"] < near[1]):
                break
    result = dict(seed=seed, kind=task.kind, success=bool(info["is_success"]), coverage=float(info["coverage"]),
                  steps=steps, wall_s=time.perf_counter() - start)
    print(f"{seed} {task.kind:8s} via {np.round(waypoint(task), 3)}: success {result['success']} coverage "
          f"{result['coverage']:.3f} steps {steps}, wall {result['wall_s']:.1f} s", flush=True)
    return result


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--figure", help="save the picture of one task per kind to this PNG")
    parser.add_argument("--planner", nargs="+", choices=("ilqr", "mppi", "ipopt", "global"),
                        help="run these planners as MPC, one after the other on the same tasks")
    parser.add_argument("--suite", default="hard/validation")
    parser.add_argument("--tasks", type=int, default=6)
    parser.add_argument("--max-steps", type=int, default=300)
    parser.add_argument("--waypoints", action="store_true", help="through one intermediate goal per task")
    parser.add_argument("--seeds", type=int, nargs="+", help="these hard tasks instead of the suite's first")
    parser.add_argument("--rho-smooth", type=float, nargs="+", help="the global planner's rho_smooth (N m)")
    parser.add_argument("--extensions", type=int, help="the global planner's search budget")
    parser.add_argument("--entry", type=float, help="the global planner's entry distance (m; 0: none)")
    parser.add_argument("--local-steps", type=int,
                        help="the global planner's local MPC first, for at most this many steps (0: none)")
    parser.add_argument("--attempts", type=int, help="the global planner's episodes simulated before acting")
    parser.add_argument("--search-only", action="store_true", help="the global planner's search alone")
    parser.add_argument("--csv", help="store each planner's rows in this CSV (docs/hard/planners.csv)")
    args = parser.parse_args(argv)
    seeds = args.seeds or get_suite(args.suite, args.tasks).seeds
    search = dict({"extensions": args.extensions} if args.extensions else {},
                  **({"entry": args.entry} if args.entry is not None else {}),
                  **({"local_steps": args.local_steps} if args.local_steps is not None else {}),
                  **({"attempts": args.attempts} if args.attempts is not None else {}))
    if args.rho_smooth and len(args.rho_smooth) > 1 and not args.search_only:
        parser.error("several --rho-smooth values need --search-only")
    if args.waypoints:
        if not (args.planner and args.seeds):
            parser.error("--waypoints needs --planner and --seeds")
        for planner in args.planner:
            for seed in args.seeds:
                run_waypoints(planner, seed, args.max_steps)
        return
    if args.figure:
        figure(args.figure)
    if args.search_only:
        search_only(seeds, args.rho_smooth or [None], search)
    for planner in args.planner or ():
        options = dict(search, **({"rho_smooth": args.rho_smooth[0]} if args.rho_smooth else {})) if planner == "global" else None
        rows = run(planner, seeds, args.max_steps, options)
        if args.csv:
            store(args.csv, planner, rows)
    if not (args.figure or args.planner or args.search_only):
        parser.error("nothing to do: pass --figure, --planner and/or --search-only")


if __name__ == "__main__":
    main()
