"""What a label of the iLQR MPC expert costs, batched over env copies.

    python benchmarks/planner_expert.py [--batches 1 16 64 128] [--steps 30] [--replan-every 10]

For each batch size B: B copies of ``pusht_gym`` (tasks of its demos split) step ``--steps``
steps with the expert's own actions (precision cost, the student's settings); the expert
plans for all copies in one vmapped iLQR call every ``--replan-every`` steps.  The first
call (the compile) is left out.  Prints, per B: seconds per batched plan, per label (one
state of one copy), and per 300-step episode of one copy (the labels of an episode, B at a
time), beside the single-env ``ILQRController``'s seconds per episode at the same settings.
"""
from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import logpush_env  # noqa: F401
from agents.evaluation.suites import get_suite
from agents.teaching.teacher import teacher_actions
from logpush_env.vector_env import make_batched
from planners.expert import ILQRExpert
from planners.ilqr import ILQRController

PRECISION = {"w_position": 30, "w_angle": 30}


def batched(n: int, steps: int, replan_every: int) -> dict:
    expert = ILQRExpert("pusht_gym", replan_every=replan_every, **PRECISION)
    env = make_batched("pusht_gym", n, rho=expert.rho)
    env.seed(int(get_suite("pusht_gym/demos", n).seeds[0]))
    env.reset()
    env.step(teacher_actions(expert, env))  # the compile
    expert.planning_s, expert.plans = 0.0, 0
    start = time.perf_counter()
    for _ in range(steps - 1):
        env.step(teacher_actions(expert, env))
    wall = time.perf_counter() - start
    labels = n * (steps - 1)
    return {"copies": n, "plans": expert.plans, "s_per_plan": expert.planning_s / max(expert.plans, 1),
            "ms_per_label": 1e3 * wall / labels, "s_per_300_step_episode": 300 * wall / labels}


def single(steps: int, replan_every: int) -> float:
    env = gym.make("logpush_env/PushTGym-v0")
    env.reset(seed=int(get_suite("pusht_gym/demos", 1).seeds[0]))
    controller = ILQRController(env, replan_every=replan_every, **PRECISION)
    env.step(controller.act())  # the compile
    start = time.perf_counter()
    for _ in range(steps - 1):
        env.step(controller.act())
    return 300 * (time.perf_counter() - start) / (steps - 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 16, 64, 128])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--replan-every", type=int, default=10)
    args = parser.parse_args()
    rows = [batched(n, args.steps, args.replan_every) for n in args.batches]
    reference = single(args.steps, args.replan_every)
    print(f"replanning every {args.replan_every} steps; single-env ILQRController: {reference:.1f} s per 300-step episode")
    print("| copies | batched plans | s per plan | ms per label | s per 300-step episode | vs single env |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['copies']} | {r['plans']} | {r['s_per_plan']:.2f} | {r['ms_per_label']:.2f} | "
              f"{r['s_per_300_step_episode']:.2f} | {reference / r['s_per_300_step_episode']:.1f}x |")


if __name__ == "__main__":
    main()
