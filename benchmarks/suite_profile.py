"""Where the test suite spends its time: the README's test command with a pytest plugin (this
file) that reads JAX's own monitoring events in every xdist worker: how many kernels XLA's
backend compiled and how long that took, the tracing and lowering, and the tests that paid
the most compile time (time paid by the processes the tests start is not counted).

    python benchmarks/suite_profile.py [--top 25] [-- extra pytest arguments]

Run it on a fresh clone with a cold compile cache (`XDG_CACHE_HOME` pointing to an empty
folder) for the numbers CI sees.  Prints a table (seconds) after pytest's own summary."""
from __future__ import annotations

import argparse
import atexit
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

OUT_VARIABLE = "LOGPUSH_SUITE_PROFILE_DIR"  # where each worker writes its events (set by main)
# JAX's monitoring events of a compile (mission_profile.py reads the same ones) -> short names
COMPILE_EVENTS = {"/jax/core/compile/backend_compile_duration": "compile",
                  "/jax/core/compile/jaxpr_trace_duration": "trace",
                  "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower"}
EVENTS = {**COMPILE_EVENTS, "/jax/compilation_cache/cache_retrieval_time_sec": "cache reads"}
_current = ["(collection)"]
_seconds = defaultdict(float)  # (test file, event) -> s
_counts = defaultdict(int)


def _listen(event, duration, **_):
    if event in EVENTS:
        _seconds[(_current[0], EVENTS[event])] += duration
        _counts[(_current[0], EVENTS[event])] += 1


def pytest_configure(config):
    """In each worker (and in a run without xdist): listen to JAX's events, write them at exit."""
    import jax.monitoring

    jax.monitoring.register_event_duration_secs_listener(_listen)
    directory = os.environ.get(OUT_VARIABLE)
    if directory:
        name = os.environ.get("PYTEST_XDIST_WORKER", "main")
        atexit.register(lambda: Path(directory, f"{name}.json").write_text(json.dumps(
            [[test, kind, seconds, _counts[(test, kind)]] for (test, kind), seconds in _seconds.items()])))


def pytest_runtest_setup(item):
    """Module fixtures are set up with their module's first test: so count by test file."""
    _current[0] = item.nodeid.split("::")[0]


def table(records: list, top: int) -> str:
    """Totals per kind of event, then the ``top`` test files by compile time."""
    totals, counts, per_file = defaultdict(float), defaultdict(int), defaultdict(lambda: defaultdict(float))
    for test, kind, seconds, count in records:
        totals[kind] += seconds
        counts[kind] += count
        per_file[test][kind] += seconds
    lines = ["| JAX event, in the pytest workers | events | s |", "|---|---|---|"]
    lines += [f"| {kind} | {counts[kind]} | {totals[kind]:.1f} |" for kind in EVENTS.values() if kind in totals]
    lines += ["", "| test file | compile s | trace s | lower s |", "|---|---|---|---|"]
    ranked = sorted(per_file.items(), key=lambda item: -item[1]["compile"])[:top]
    lines += [f"| {test} | {k['compile']:.1f} | {k['trace']:.1f} | {k['lower']:.1f} |" for test, k in ranked]
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=25, help="test files listed (25)")
    parser.add_argument("pytest_args", nargs="*", help="after --: more pytest arguments (e.g. a test file)")
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as directory:
        env = {**os.environ, OUT_VARIABLE: directory,
               "PYTHONPATH": os.pathsep.join([str(root / "benchmarks"), os.environ.get("PYTHONPATH", "")])}
        start = time.perf_counter()
        command = [sys.executable, "-m", "pytest", "-q", "-n", "auto", "--dist", "loadgroup", "-p", "suite_profile",
                   *(args.pytest_args or ["tests"])]
        done = subprocess.run(command, cwd=root, env=env)
        wall = time.perf_counter() - start
        records = [r for f in sorted(Path(directory).glob("*.json")) for r in json.loads(f.read_text())]
    print(f"\nsuite wall time {wall:.0f} s (pytest exit status {done.returncode})\n")
    print(table(records, args.top))


if __name__ == "__main__":
    main()
