"""Ray's overhead on a sweep: the same tiny PPO jobs in-process (one after another) and
through a local Ray instance with 1 and 2 workers, without and with JAX's persistent
compilation cache in the workers (cold: an empty cache directory; warm: the same directory
again), wall time of the whole sweep (Ray's start, its workers' imports and compiles
included).  The in-process run once more in a fresh process with the warm cache, so that
Ray with the cache has a like-for-like baseline; and Ray's start and shutdown alone.
Prints a table with the load average (1 min) before and after each row.

    python benchmarks/sweep_overhead.py [--jobs 4] [--timesteps 4096] [--workers 1 2]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from agents.executor import CACHE_VARIABLE, cache_env, ray_session
from agents.rl.sweep import sweep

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


def in_process_cached_s(jobs: int, timesteps: int, cache: str) -> float:
    """``sweep_wall_s`` in-process in a fresh Python whose JAX uses the compilation cache
    ``cache`` (the imports before the sweep not counted)."""
    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); from sweep_overhead import sweep_wall_s; "
            f"print(sweep_wall_s({jobs}, {timesteps}, 'local'))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env={**os.environ, **cache_env(cache)})
    return float(done.stdout.split()[-1])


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
    parser.add_argument("--no-cache-rows", action="store_true", help="skip the Ray rows without the compilation cache")
    args = parser.parse_args(argv)
    rows = []  # (label, wall s, cached, load before, load after)

    def measure(label, cached, run):
        load = os.getloadavg()[0]
        rows.append((label, run(), cached, load, os.getloadavg()[0]))
        print(f"{label}: {rows[-1][1]:.1f} s", file=sys.stderr, flush=True)

    measure("local (in-process)", False, lambda: sweep_wall_s(args.jobs, args.timesteps, "local"))
    with tempfile.TemporaryDirectory() as cache:
        for workers in args.workers:
            name = f"ray, {workers} worker{'s' * (workers > 1)}"
            if not args.no_cache_rows:
                measure(f"{name}, no cache", False, lambda: sweep_wall_s(args.jobs, args.timesteps, "ray", workers))
            if workers == args.workers[0]:
                measure(f"{name}, cache cold", False, lambda: sweep_wall_s(args.jobs, args.timesteps, "ray", workers, cache))
                measure("local (in-process), cache warm", True, lambda: in_process_cached_s(args.jobs, args.timesteps, cache))
            measure(f"{name}, cache warm", True, lambda: sweep_wall_s(args.jobs, args.timesteps, "ray", workers, cache))
        files = [f for f in Path(cache).rglob("*") if f.is_file()]
        size = f"compilation cache: {len(files)} files, {sum(f.stat().st_size for f in files) / 1e6:.1f} MB"
    for workers in args.workers:
        measure(f"ray start + shutdown, {workers} CPUs", None, lambda: ray_start_s(workers))
    base = {False: rows[0][1], True: next(r[1] for r in rows if r[2])}
    print(f"{'executor':34s} {'jobs':>4s} {'steps/job':>9s} {'wall s':>7s} {'vs local':>8s} {'vs local, same cache':>20s} "
          f"{'load before/after':>17s}")
    for label, wall, cached, before, after in rows:
        ratios = (f"{wall / rows[0][1]:7.2f}x {wall / base[cached]:19.2f}x" if cached is not None else f"{'-':>8s} {'-':>20s}")
        print(f"{label:34s} {args.jobs:4d} {args.timesteps:9d} {wall:7.1f} {ratios} {before:8.2f}/{after:.2f}")
    print(size)


if __name__ == "__main__":
    main()
