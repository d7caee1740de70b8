"""Ray's overhead on a sweep: the same tiny PPO jobs in-process (one after another) and
through a local Ray instance with 1 and 2 workers, without and with JAX's persistent
compilation cache in the workers (cold: an empty cache directory; warm: the same directory
again), wall time of the whole sweep (Ray's start, its workers' imports and compiles
included).  Also Ray's start and shutdown alone.  Prints a table and the load average
(1 min) before and after each row.

    python benchmarks/sweep_overhead.py [--jobs 4] [--timesteps 4096] [--workers 1 2]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from agents.executor import CACHE_VARIABLE, ray_session
from agents.sweep import sweep

BOX = "logpush_env/PushBox-v0"
TINY = dict(n_envs=16, n_eval_tasks=4, overrides=dict(n_steps=64, batch_size=256, n_epochs=2))


def sweep_wall_s(jobs: int, timesteps: int, executor: str, workers=None, cache: str = "off") -> float:
    """Wall time (s) of the sweep, Ray workers with the compilation cache ``cache`` (a
    directory, or ``off``)."""
    os.environ[CACHE_VARIABLE] = cache
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        sweep("ppo", BOX, timesteps, out, list(range(jobs)), executor=executor, workers=workers, progress=False,
              eval_freq=timesteps, **TINY)
        return time.perf_counter() - start


def ray_start_s(workers: int) -> float:
    """Wall time (s) of starting a local Ray instance and shutting it down."""
    start = time.perf_counter()
    with ray_session(workers, compile_cache=False):
        pass
    return time.perf_counter() - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--jobs", type=int, default=4)
    parser.add_argument("--timesteps", type=int, default=4096, help="env steps per job")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="local Ray worker counts")
    parser.add_argument("--no-cache-rows", action="store_true", help="skip the rows without the compilation cache")
    args = parser.parse_args(argv)
    print(f"{'executor':34s} {'jobs':>4s} {'steps/job':>9s} {'wall s':>7s} {'vs local':>8s} {'load before/after':>17s}")

    def line(label, wall, base, load):
        ratio = f"{wall / base:7.2f}x" if base else f"{'-':>8s}"
        print(f"{label:34s} {args.jobs:4d} {args.timesteps:9d} {wall:7.1f} {ratio} "
              f"{load:8.2f}/{os.getloadavg()[0]:.2f}", flush=True)

    load = os.getloadavg()[0]
    base = sweep_wall_s(args.jobs, args.timesteps, "local")
    line("local (in-process)", base, base, load)
    with tempfile.TemporaryDirectory() as cache:
        for workers in args.workers:
            runs = [("no cache", "off")] if not args.no_cache_rows else []
            runs += [("cache cold", cache)] if workers == args.workers[0] else []
            runs += [("cache warm", cache)]
            for label, where in runs:
                load = os.getloadavg()[0]
                wall = sweep_wall_s(args.jobs, args.timesteps, "ray", workers, where)
                line(f"ray, {workers} worker{'s' * (workers > 1)}, {label}", wall, base, load)
        files = [f for f in Path(cache).rglob("*") if f.is_file()]
        print(f"compilation cache: {len(files)} files, {sum(f.stat().st_size for f in files) / 1e6:.1f} MB")
    for workers in args.workers:
        load = os.getloadavg()[0]
        line(f"ray start + shutdown, {workers} CPUs", ray_start_s(workers), None, load)


if __name__ == "__main__":
    main()
