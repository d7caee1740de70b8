"""MPPI variants as MPC on a seeded task suite: success with its 95% bootstrap interval, mean
final coverage, planning time per episode (median and mean) and steps, one row per variant.

A variant is a name and MPPI options (``planners.mppi.MPPIOptions`` fields).  Choose among
them on the validation suite and report the chosen one on the test suite:

    python benchmarks/mppi_variants.py --suite pusht/validation --tasks 20
    python benchmarks/mppi_variants.py --suite pusht/test --tasks 100 --variants default icem \\
        --executor ray --workers 2 --out mppi_test.csv

``--exec-rho`` executes in an env at another rho (the model rho stays each variant's own, the
env's by default; ``--model-rho`` sets it for every variant).
"""
from __future__ import annotations

import argparse
import csv
import time
from functools import partial

import numpy as np

import logpush_env  # noqa: F401  (registers the ids)
from agents.evaluation.statistics import format_interval, interval_estimates
from agents.evaluation.suites import get_suite
from agents.executor import add_executor_arguments, chunks, run_jobs
from planners.evaluation import controller_task, planner_controller, run_tasks

VARIANTS = {  # the defaults are coloured noise (beta 2) with the elite kept
    "white": dict(noise_beta=0.0, keep_elite=False),
    "default": {},
    "colored": dict(keep_elite=False),
    "more_samples": dict(samples=256),
    "longer": dict(horizon=40),
    "icem": dict(samples=256, horizon=40),
    "one_iteration": dict(iterations=1),  # per control step after the first plan (the default: 2)
    "fewer_samples": dict(samples=64),
    "less_noise": dict(noise=0.125),  # half the default perturbation (units of u_max)
    "more_iterations": dict(iterations=4),
    "many_iterations": dict(iterations=8),
    "more_iterations_less_noise": dict(iterations=4, noise=0.125),
}
COLUMNS = ("variant", "success", "coverage_mean", "plan_s_median", "plan_s_mean", "steps_mean")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--suite", default="pusht/validation", help="'<preset>/<split>' (pusht/validation)")
    parser.add_argument("--tasks", type=int, default=20, help="first tasks of the suite (20)")
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), help=f"among {list(VARIANTS)}")
    parser.add_argument("--exec-rho", type=float, default=None, help="the env's rho, N m (the preset's)")
    parser.add_argument("--model-rho", type=float, default=None, help="every variant's model rho, N m (the env's)")
    parser.add_argument("--max-steps", type=int, default=300)
    parser.add_argument("--tasks-per-job", type=int, default=None, help="tasks per executor job (all of a variant)")
    parser.add_argument("--out", default=None, help="CSV of one row per (variant, task)")
    add_executor_arguments(parser, "the variants' tasks")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.variants) - set(VARIANTS))
    if unknown:
        parser.error(f"unknown variant(s) {unknown}; choose among {list(VARIANTS)}")
    suite = get_suite(args.suite, args.tasks)
    env_kwargs = {} if args.exec_rho is None else {"rho": args.exec_rho}
    jobs, owners = [], []
    for name in args.variants:
        options = dict(VARIANTS[name], **({} if args.model_rho is None else {"model_rho": args.model_rho}))
        make = partial(planner_controller, name="mppi", options=options)
        episode = partial(controller_task, max_steps=args.max_steps)
        for seeds in chunks(suite.seeds, args.tasks_per_job or len(suite.seeds)):
            jobs.append(dict(env_id=suite.env_id, make_controller=make, seeds=seeds, episode=episode,
                             env_kwargs=env_kwargs))
            owners.append(name)
    tick = time.perf_counter()
    results = run_jobs(run_tasks, jobs, executor=args.executor, workers=args.workers, address=args.address,
                       desc="mppi variants")
    rows = {name: [] for name in args.variants}
    for name, job_rows in zip(owners, results):
        rows[name].extend(job_rows)
    print(f"{suite.name}, {len(suite.seeds)} tasks, exec rho {args.exec_rho or 'env'}, "
          f"model rho {args.model_rho or 'env'}: {time.perf_counter() - tick:.0f} s in all")
    print("| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS))
    for name in args.variants:
        r = rows[name]
        est = interval_estimates({name: [float(x["success"]) for x in r]})[name]  # over tasks
        plan = [x["plan_time_s"] for x in r]
        print(f"| {name} {VARIANTS[name] or ''} | {format_interval(est['mean'], est['mean_ci'])} | "
              f"{np.mean([x['coverage'] for x in r]):.3f} | {np.median(plan):.2f} | {np.mean(plan):.2f} | "
              f"{np.mean([x['steps'] for x in r]):.0f} |")
    if args.out:
        with open(args.out, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["variant", "seed", "success", "coverage", "steps", "plan_time_s"])
            for name in args.variants:
                for seed, x in zip(suite.seeds, rows[name]):
                    writer.writerow([name, seed, int(x["success"]), x["coverage"], x["steps"], x["plan_time_s"]])


if __name__ == "__main__":
    main()
