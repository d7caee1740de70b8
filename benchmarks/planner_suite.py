"""Planner benchmark on the standard seeded task suites: IPOPT (the transcription),
iLQR and MPPI (shooting on the differentiable step), each as a receding-horizon
controller (``planners.make_controller``) and, for IPOPT and iLQR, open loop (the
controller's first plan played to its end, ``planners.controller.OpenLoop``).  Task k
of a preset is its env reset with seed ``--seed + k``
(``gymnasium.make(env_id).reset(seed=S + k)``); the default base seed 1_000_000 is the RL
side's ``<preset>/test`` suite, so both are scored on the same tasks.

Every task runs in three settings (plan rho -> execution rho): the env's rho (1e-4) ->
the same; 1e-4 -> the near-hard ``--hard-rho`` (the planner's model is smoother than
the world); and the near-hard rho -> the same (IPOPT and iLQR continue their schedule
1e-3 -> 1e-4 -> 1e-5 -> 1e-6 down to it; MPPI samples on the near-hard model).  The
execution env has the exact geometry unless ``--exec-smoothing``.  Prints a summary
table and writes one CSV row per (task, planner, mode, plan rho, execution rho).  First
it prints a throughput table: iLQR planning ``--batch`` tasks in one vmapped call
against IPOPT planning them one by one.  ``--ipopt-variants log_domain relaxed`` runs
instead IPOPT alone with each transcription (``PlanOptions.complementarity``), MPC and
open loop, planned and executed at the env's rho, and prints their iterations.  The tasks
run as jobs of ``--executor`` (``agents.executor``: in-process by default, or Ray with
``--workers`` / ``--address``), one per (planner, setting, mode) or per ``--tasks-per-job``
tasks, with the same rows but for wall times; the throughput table always runs in-process.

    python benchmarks/planner_suite.py --tasks 20 --out planner_suite.csv
    python benchmarks/planner_suite.py --tasks 20 --batch 0 --executor ray --workers 2
    python benchmarks/planner_suite.py --tasks 8 --batch 0 --ipopt-variants log_domain relaxed
"""
from __future__ import annotations

import argparse
import csv
import math
import time
from functools import partial

import gymnasium as gym
import numpy as np

import logpush_env  # noqa: F401  (registers the ids)
from agents.executor import add_executor_arguments, chunks, run_jobs
from logpush_env.params import preset as preset_params
from logpush_env.registration import ENV_IDS
from planners import ILQROptions, plan
from planners.evaluation import controller_task, planner_controller, run_tasks
from planners.ilqr import solve
from planners.initial_guess import heuristic_controls
from planners.options import COMPLEMENTARITY
from planners.plan import task_goal

IDS = {preset: env_id for env_id, preset in ENV_IDS.items()}
PLANNERS = ("ipopt", "ilqr", "mppi")
HARD_SCHEDULE = (1e-3, 1e-4, 1e-5, 1e-6)
FIELDS = (
    "preset", "task", "planner", "mode", "plan_rho", "exec_rho", "success", "coverage", "pos_error_mm",
    "angle_error_deg", "steps", "plans", "plans_ok", "plan_time_s",
)


def planner_options(name: str, plan_rho: float, env_rho: float, horizon) -> dict:
    """The options of planner ``name`` planning at ``plan_rho`` (its defaults otherwise)."""
    if name == "mppi":
        return dict(model_rho=plan_rho)
    options = dict(final_rho=plan_rho, **({"horizon": horizon} if horizon and name == "ipopt" else {}))
    if plan_rho < env_rho:
        options["schedule"] = tuple(r for r in HARD_SCHEDULE if r > plan_rho)
    return options


def suite_jobs(preset, args, settings):
    """Executor jobs (``planners.evaluation.run_tasks``) of one preset: per (planner,
    options, mode), chunks of ``args.tasks_per_job`` tasks (all tasks: one job).
    ``settings``: (planner, plan rho, execution rho, options, modes, extra row fields)."""
    env_id = IDS[preset]
    smoothing = {"smoothing": args.exec_smoothing} if args.exec_smoothing else {}
    jobs, metas = [], []
    for name, plan_rho, exec_rho, options, modes, extra in settings:
        for mode in modes:
            make = partial(planner_controller, name=name, options=options, open_loop=mode == "open-loop")
            for tasks in chunks(range(args.tasks), args.tasks_per_job):
                jobs.append(dict(env_id=env_id, make_controller=make, seeds=[args.seed + t for t in tasks],
                                 episode=partial(controller_task, max_steps=args.mpc_steps),
                                 env_kwargs=dict(smoothing, rho=exec_rho)))
                metas.append((tasks, dict(preset=preset, planner=name, mode=mode, plan_rho=plan_rho, exec_rho=exec_rho), extra))
    return jobs, metas


def run_suite(args, variants: bool = False):
    """CSV rows (dicts) of every task of every preset, the jobs run by ``args.executor``:
    the planners in their three settings, or (``variants``) IPOPT with each
    ``args.ipopt_variants`` complementarity at the env's rho, with its ``iterations`` and
    ``solve_s`` (IPOPT's own time, no NLP building) of the episode's kept plans (MPC: the
    candidates not kept are in ``plan_time_s`` only)."""
    jobs, metas = [], []
    for preset in args.presets:
        env_rho = float(preset_params(preset).rho)
        if variants:
            horizon = {"horizon": args.horizon} if args.horizon else {}
            settings = [("ipopt", env_rho, env_rho, dict(complementarity=v, **horizon), ("mpc", "open-loop"), dict(variant=v))
                        for v in args.ipopt_variants]
        else:
            settings = [(name, plan_rho, exec_rho, planner_options(name, plan_rho, env_rho, args.horizon),
                         ("mpc",) if name == "mppi" or args.no_open_loop else ("mpc", "open-loop"), {})
                        for name in args.planners
                        for plan_rho, exec_rho in ((env_rho, env_rho), (env_rho, args.hard_rho), (args.hard_rho, args.hard_rho))]
        more = suite_jobs(preset, args, settings)
        jobs += more[0]
        metas += more[1]
    results = run_jobs(run_tasks, jobs, executor=args.executor, workers=args.workers, address=args.address,
                       desc="planner suite")
    return [row(task, meta, result, extra, variants) for (tasks, meta, extra), done in zip(metas, results)
            for task, result in zip(tasks, done)]


def row(task, meta, result, extra, ipopt_stats: bool) -> dict:
    """One CSV row of ``controller_task``'s ``result`` for ``task``, with ``meta`` (preset,
    planner, mode, rhos) and ``extra`` (the variant) and, with ``ipopt_stats``, IPOPT's
    iterations and solve time."""
    out = dict(
        preset=meta["preset"], task=task, planner=meta["planner"], mode=meta["mode"], plan_rho=meta["plan_rho"],
        exec_rho=meta["exec_rho"], success=result["success"], coverage=round(result["coverage"], 4),
        pos_error_mm=round(1e3 * result["pos_error"], 2), angle_error_deg=round(math.degrees(result["angle_error"]), 2),
        steps=result["steps"], plans=result["plans"], plans_ok=result["plans_ok"],
        plan_time_s=round(result["plan_time_s"], 3), **extra,
    )
    if ipopt_stats:
        out.update(iterations=result["iterations"], solve_s=round(result["solve_s"], 3))
    return out


def summary(rows):
    """Markdown table: one line per (preset, planner, mode, plan rho, execution rho)."""
    head = (
        "| preset | planner | mode | plan rho | exec rho | success | coverage (median) | pos err mm (median) "
        "| angle err deg (median) | plans converged | steps (median) | plan time s per episode (median / max) |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    order = {p: i for i, p in enumerate(PLANNERS)}
    keys = sorted({(r["preset"], r["planner"], r["mode"], r["plan_rho"], r["exec_rho"]) for r in rows},
                  key=lambda k: (k[0], order[k[1]], k[2], -k[4], -k[3]))
    for key in keys:
        sel = [r for r in rows if (r["preset"], r["planner"], r["mode"], r["plan_rho"], r["exec_rho"]) == key]
        med = lambda f: float(np.median([r[f] for r in sel]))  # noqa: E731
        preset, name, mode, plan_rho, exec_rho = key
        lines.append(
            f"| {preset} | {name} | {mode} | {plan_rho:g} | {exec_rho:g} | {sum(r['success'] for r in sel)}/{len(sel)} | "
            f"{med('coverage'):.3f} | {med('pos_error_mm'):.1f} | {med('angle_error_deg'):.1f} | "
            f"{sum(r['plans_ok'] for r in sel)}/{sum(r['plans'] for r in sel)} | {med('steps'):.0f} | "
            f"{med('plan_time_s'):.2f} / {max(r['plan_time_s'] for r in sel):.2f} |"
        )
    return "\n".join(lines)


def variant_table(rows) -> str:
    """Markdown table: one line per (preset, mode, variant)."""
    head = (
        "| preset | mode | complementarity | success | final rounds converged | IPOPT iterations per episode (median / max) "
        "| plan time s per episode (median / max) | IPOPT solve s per episode (median) | ms per iteration (median) |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for key in sorted({(r["preset"], r["mode"], r["variant"]) for r in rows}, key=lambda k: (k[0], k[1] != "mpc", k[2])):
        sel = [r for r in rows if (r["preset"], r["mode"], r["variant"]) == key]
        its, times = [r["iterations"] for r in sel], [r["plan_time_s"] for r in sel]
        lines.append(
            f"| {key[0]} | {key[1]} | {key[2]} | {sum(r['success'] for r in sel)}/{len(sel)} | "
            f"{sum(r['plans_ok'] for r in sel)}/{sum(r['plans'] for r in sel)} | {np.median(its):.0f} / {max(its)} | "
            f"{np.median(times):.2f} / {max(times):.2f} | {np.median([r['solve_s'] for r in sel]):.2f} | "
            f"{np.median([1e3 * r['solve_s'] / max(r['iterations'], 1) for r in sel]):.2f} |"
        )
    return "\n".join(lines)


def batched(preset, args) -> dict:
    """Planning throughput: iLQR on ``args.batch`` tasks in one call (after a compile
    call) against IPOPT's ``plan`` one by one on the first ``args.ipopt_tasks`` of them,
    both open loop over ``args.horizon`` steps at the env's rho from the heuristic guess."""
    env = gym.make(IDS[preset])
    base = env.unwrapped
    starts, goals = [], []
    for task in range(args.batch):
        env.reset(seed=args.seed + task)
        starts.append(base.q)
        goals.append(task_goal(env, base.q))
    options = ILQROptions(horizon=args.horizon)

    def ilqr():
        guesses = [heuristic_controls(base.params, q, g, args.horizon) for q, g in zip(starts, goals)]
        return solve(base.params, np.array(starts), np.array(goals), np.array(guesses), options)

    ilqr()  # compile
    tic = time.perf_counter()
    ilqr()
    ilqr_s = time.perf_counter() - tic
    tic = time.perf_counter()
    ok = sum(plan(env, starts[k], goals[k], horizon=args.horizon).success for k in range(args.ipopt_tasks))
    ipopt_s = time.perf_counter() - tic
    env.close()
    return dict(preset=preset, batch=args.batch, ilqr_s=ilqr_s, ilqr_rate=args.batch / ilqr_s,
                ipopt_tasks=args.ipopt_tasks, ipopt_ok=ok, ipopt_s=ipopt_s, ipopt_rate=args.ipopt_tasks / ipopt_s)


def batched_table(rows) -> str:
    head = "| preset | iLQR: tasks in one call | s | tasks/s | IPOPT: tasks one by one (converged) | s | tasks/s | ratio |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        lines.append(f"| {r['preset']} | {r['batch']} | {r['ilqr_s']:.2f} | {r['ilqr_rate']:.1f} | {r['ipopt_tasks']} ({r['ipopt_ok']}) "
                     f"| {r['ipopt_s']:.2f} | {r['ipopt_rate']:.2f} | {r['ilqr_rate'] / r['ipopt_rate']:.1f}x |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--presets", nargs="+", default=list(IDS), choices=list(IDS))
    parser.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=PLANNERS)
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1_000_000, help="base seed: task k is the env reset with seed + k (the test suite's)")
    parser.add_argument("--horizon", type=int, default=60, help="IPOPT's horizon (iLQR and MPPI: their defaults)")
    parser.add_argument("--mpc-steps", type=int, default=300, help="episode cap (the env's time limit)")
    parser.add_argument("--hard-rho", type=float, default=1e-6, help="near-hard-contact rho, N m")
    parser.add_argument("--exec-smoothing", type=float, default=0.0, help="smoothing (m) of the execution env; 0: the standard exact env")
    parser.add_argument("--no-open-loop", action="store_true", help="MPC rows only")
    parser.add_argument("--batch", type=int, default=64, help="tasks of the batched-iLQR throughput table (0: skip it)")
    parser.add_argument("--ipopt-tasks", type=int, default=8, help="tasks IPOPT plans one by one for that table")
    parser.add_argument("--no-suite", action="store_true", help="only the throughput table")
    parser.add_argument("--ipopt-variants", nargs="+", choices=COMPLEMENTARITY,
                        help="run only IPOPT with these complementarity transcriptions (MPC and open loop, at the env's rho)")
    parser.add_argument("--out", default="planner_suite.csv")
    add_executor_arguments(parser, "the tasks (jobs of --tasks-per-job tasks)", tasks_per_job=True)
    args = parser.parse_args(argv)
    if args.batch > 0:
        print(batched_table([batched(preset, args) for preset in args.presets]), flush=True)
    if args.ipopt_variants:
        rows = run_suite(args, variants=True)
        with open(args.out, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=FIELDS + ("variant", "iterations", "solve_s"))
            writer.writeheader()
            writer.writerows(rows)
        print(variant_table(rows))
        return
    if args.no_suite:
        return
    rows = run_suite(args)
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    print(summary(rows))


if __name__ == "__main__":
    main()
