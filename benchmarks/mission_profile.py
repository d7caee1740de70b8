"""Where `logpush mission` spends its time: imports, then each method's job (env and
controller built, stored model loaded, the episodes run), and within each the JAX time
that a fresh clone pays once (tracing, lowering to MLIR, XLA's backend compile), read from
JAX's own monitoring events.

    python benchmarks/mission_profile.py [--world logpush|gym-pusht] [--tasks 3]

Run it on a fresh clone with a cold compile cache for the numbers a new user sees (it is
the mission itself, with timers around it).  Prints a table (seconds)."""
from __future__ import annotations

import argparse
import time
from collections import defaultdict
from functools import partial

START = time.perf_counter()
import jax  # noqa: E402

import logpush_env  # noqa: E402,F401
from agents.compare import compare as compare_module  # noqa: E402
from agents.compare.mission import mission  # noqa: E402
from suite_profile import COMPILE_EVENTS  # noqa: E402  (this folder)


def label(make_controller) -> str:
    """A short name for a job's controller factory (a function or a partial of one)."""
    if isinstance(make_controller, partial):  # the planner's name, or the stored model's folder
        args = [str(a) for a in (*make_controller.args, *make_controller.keywords.values()) if isinstance(a, str)]
        return f"{make_controller.func.__name__}({', '.join('/'.join(a.split('/')[-2:]) for a in args)})"[:60]
    return getattr(make_controller, "__name__", type(make_controller).__name__)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="logpush", choices=("logpush", "gym-pusht"))
    parser.add_argument("--tasks", type=int, default=3)
    args = parser.parse_args()
    imports = time.perf_counter() - START
    totals, rows, current = defaultdict(float), [], {"jax": None}

    def listener(event: str, duration: float, **_) -> None:
        if event in COMPILE_EVENTS:
            totals[COMPILE_EVENTS[event]] += duration
            if current["jax"] is not None:
                current["jax"][COMPILE_EVENTS[event]] += duration

    jax.monitoring.register_event_duration_secs_listener(listener)
    run_tasks = compare_module.run_tasks

    def timed(env_id, make_controller, seeds, episode, env_kwargs=None):
        current["jax"], tick = defaultdict(float), time.perf_counter()
        result = run_tasks(env_id, make_controller, seeds, episode, env_kwargs)
        rows.append({"job": label(make_controller), "wall": time.perf_counter() - tick, **current["jax"]})
        current["jax"] = None
        return result

    compare_module.run_tasks = timed
    tick = time.perf_counter()
    mission(args.tasks, out=f"logpush_out/mission_profile_{args.world}", world=args.world, progress=False)
    total = time.perf_counter() - tick
    print("| part | wall s | JAX trace s | JAX lower s | XLA compile s |\n|---|---:|---:|---:|---:|")
    print(f"| imports (jax, logpush_env, agents) | {imports:.1f} | - | - | - |")
    for row in rows:
        print(f"| {row['job']} | {row['wall']:.1f} | {row.get('trace', 0):.1f} | {row.get('lower', 0):.1f} | "
              f"{row.get('compile', 0):.1f} |")
    jobs = sum(row["wall"] for row in rows)
    print(f"| the rest (method setup, picture, GIF, files) | {total - jobs:.1f} | - | - | - |")
    print(f"| **mission, all** | **{imports + total:.1f}** | {totals['trace']:.1f} | {totals['lower']:.1f} | "
          f"{totals['compile']:.1f} |")


if __name__ == "__main__":
    main()
