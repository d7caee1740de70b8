"""Ray's overhead on a sweep: the same tiny PPO jobs in-process (one after another) and
through a local Ray instance with 1 and 2 workers, wall time of the whole sweep (Ray's
start and its workers' JAX compiles included).

    python benchmarks/sweep_overhead.py [--jobs 4] [--timesteps 4096] [--workers 1 2]
"""
from __future__ import annotations

import argparse
import tempfile
import time

from agents.sweep import sweep

BOX = "logpush_env/PushBox-v0"
TINY = dict(n_envs=16, n_eval_tasks=4, overrides=dict(n_steps=64, batch_size=256, n_epochs=2))


def sweep_wall_s(jobs: int, timesteps: int, executor: str, workers=None) -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        sweep("ppo", BOX, timesteps, out, list(range(jobs)), executor=executor, workers=workers, progress=False,
              eval_freq=timesteps, **TINY)
        return time.perf_counter() - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--jobs", type=int, default=4)
    parser.add_argument("--timesteps", type=int, default=4096, help="env steps per job")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="local Ray worker counts")
    args = parser.parse_args(argv)
    print(f"{'executor':18s} {'jobs':>4s} {'steps/job':>9s} {'wall s':>7s} {'vs local':>8s}")
    base = sweep_wall_s(args.jobs, args.timesteps, "local")
    print(f"{'local':18s} {args.jobs:4d} {args.timesteps:9d} {base:7.1f} {1.0:7.2f}x", flush=True)
    for workers in args.workers:
        wall = sweep_wall_s(args.jobs, args.timesteps, "ray", workers)
        print(f"{f'ray, {workers} workers':18s} {args.jobs:4d} {args.timesteps:9d} {wall:7.1f} {wall / base:7.2f}x",
              flush=True)


if __name__ == "__main__":
    main()
