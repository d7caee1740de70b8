"""Planner benchmark on the standard seeded task suites: task k of a preset is its env
reset with seed ``--seed + k`` (``gymnasium.make(env_id).reset(seed=S + k)``); the
default base seed 1_000_000 is the RL side's ``<preset>/test`` suite, so both are
scored on the same tasks.  Each task is planned open-loop (once) and run with the MPC
controller; both are executed in the standard env (exact geometry unless
``--exec-smoothing``) at the planner's final rho (the env's default) and at a much
smaller, near-hard-contact rho.  Prints a summary table and writes one CSV row per
(task, mode, execution rho).

    python benchmarks/planner_suite.py --tasks 20 --out planner_suite.csv
"""
from __future__ import annotations

import argparse
import csv
import math

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import logpush_env  # noqa: F401  (registers the ids)
from logpush_env.registration import ENV_IDS
from planners import MPCController, plan
from planners.evaluation import replay, run_controller

IDS = {preset: env_id for env_id, preset in ENV_IDS.items()}
FIELDS = (
    "preset", "task", "mode", "exec_rho", "success", "coverage", "pos_error_mm", "angle_error_deg",
    "steps", "iterations", "max_round_iterations", "plan_time_s", "solves", "solves_ok", "solves_acceptable",
)


def run_preset(preset, args):
    """CSV rows (dicts) of every task of one preset."""
    env = gym.make(IDS[preset], **({"smoothing": args.exec_smoothing} if args.exec_smoothing else {}))
    plan_rho = float(env.unwrapped.rho)
    options = dict(horizon=args.horizon)
    controller = MPCController(env, replan_every=args.replan_every, final_rho=plan_rho, **options)
    rows = []
    for task in tqdm(range(args.tasks), desc=preset):
        env.reset(seed=args.seed + task)
        start, goal = env.unwrapped.q, env.unwrapped.goal
        result = plan(env, start, goal, final_rho=plan_rho, **options)
        for exec_rho in (plan_rho, args.hard_rho):
            env.unwrapped.set_rho(exec_rho)
            episode = replay(env, start, goal, result.actions)
            rows.append(row(preset, task, "open-loop", exec_rho, episode, [result]))
            episode = run_controller(env, start, goal, controller, args.mpc_steps or 2 * args.horizon)
            rows.append(row(preset, task, "mpc", exec_rho, episode, controller.plans))
        env.unwrapped.set_rho(plan_rho)
    env.close()
    return rows


def row(preset, task, mode, exec_rho, episode, plans):
    """One CSV row; ``plans``: the PlanResults the episode used (their final rounds' IPOPT
    status counts: success, and apart from it IPOPT's acceptable-level stops)."""
    info = episode.info
    return dict(
        preset=preset, task=task, mode=mode, exec_rho=exec_rho, success=bool(info["is_success"]),
        coverage=round(float(info["coverage"]), 4), pos_error_mm=round(1e3 * info["pos_error"], 2),
        angle_error_deg=round(math.degrees(info["angle_error"]), 2), steps=episode.steps,
        iterations=sum(p.iterations for p in plans), max_round_iterations=max(r.iterations for p in plans for r in p.rounds),
        plan_time_s=round(sum(p.wall_time_s for p in plans), 3),
        solves=len(plans), solves_ok=sum(p.success for p in plans), solves_acceptable=sum(p.rounds[-1].acceptable for p in plans),
    )


def summary(rows):
    """Markdown table: one line per (preset, mode, execution rho)."""
    head = (
        "| preset | mode | exec rho | success | coverage (median) | pos err mm (median) | angle err deg (median) "
        "| IPOPT success (final rounds) | acceptable | iterations per episode (median / max) | max iterations of a round "
        "| plan time s per episode (median / max) |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    keys = sorted({(r["preset"], r["mode"], r["exec_rho"]) for r in rows}, key=lambda k: (k[0], k[1], -k[2]))
    for preset, mode, rho in keys:
        sel = [r for r in rows if (r["preset"], r["mode"], r["exec_rho"]) == (preset, mode, rho)]
        med = lambda f: float(np.median([r[f] for r in sel]))  # noqa: E731
        lines.append(
            f"| {preset} | {mode} | {rho:g} | {sum(r['success'] for r in sel)}/{len(sel)} | {med('coverage'):.3f} | "
            f"{med('pos_error_mm'):.1f} | {med('angle_error_deg'):.1f} | {sum(r['solves_ok'] for r in sel)}/{sum(r['solves'] for r in sel)} | "
            f"{sum(r['solves_acceptable'] for r in sel)} | {med('iterations'):.0f} / {max(r['iterations'] for r in sel)} | "
            f"{max(r['max_round_iterations'] for r in sel)} | {med('plan_time_s'):.2f} / {max(r['plan_time_s'] for r in sel):.2f} |"
        )
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--presets", nargs="+", default=list(IDS), choices=list(IDS))
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1_000_000, help="base seed: task k is the env reset with seed + k (the test suite's)")
    parser.add_argument("--horizon", type=int, default=60)
    parser.add_argument("--replan-every", type=int, default=10)
    parser.add_argument("--mpc-steps", type=int, default=None, help="episode cap for MPC (default: 2 x horizon)")
    parser.add_argument("--hard-rho", type=float, default=1e-6, help="near-hard-contact rho for execution, N m")
    parser.add_argument("--exec-smoothing", type=float, default=0.0, help="smoothing (m) of the execution env; 0: the standard exact env")
    parser.add_argument("--out", default="planner_suite.csv")
    args = parser.parse_args(argv)
    rows = [r for preset in args.presets for r in run_preset(preset, args)]
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    print(summary(rows))


if __name__ == "__main__":
    main()
