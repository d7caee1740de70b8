"""Steps per second: the single env through gymnasium.make, the native vector env at
several sizes and, when it is installed (``pip install -e .[bench]``), gym-pusht's
single env, measured side by side in one run, on state observations and on 96x96
pixel observations.

    python benchmarks/throughput.py [--env logpush_env/PushT-v0] [--steps 3000] [--repeats 3]

Each measurement is repeated and the best rate kept (shared machines are noisy);
ratios are taken between numbers of the same run.
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

import logpush_env  # noqa: F401  (registers the ids)


def single_env_rate(env, steps: int, seed: int = 0) -> float:
    """Random actions from the action space, resets included."""
    env.action_space.seed(seed)
    env.reset(seed=seed)
    for _ in range(50):  # warm up (compiles)
        env.step(env.action_space.sample())
    env.reset(seed=seed)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector_env_rate(env_id: str, num_envs: int, calls: int, seed: int = 0, obs_type: str = "state") -> float:
    env = gym.make_vec(env_id, num_envs=num_envs, obs_type=obs_type)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, (calls, num_envs, 2))
    for a in actions[:5]:
        env.step(a)
    start = time.perf_counter()
    for a in actions:
        env.step(a)
    return calls * num_envs / (time.perf_counter() - start)


def best(measure, repeats):
    return max(measure() for _ in range(repeats))


def async_dispatch_rate(env_id: str, steps: int, repeats: int) -> float:
    """The single env with JAX's asynchronous CPU dispatch, which importing logpush_env
    turns off (a process-wide setting read once, so it is measured in a child process)."""
    cmd = [sys.executable, __file__, "--env", env_id, "--steps", str(steps), "--repeats", str(repeats), "--single-async"]
    return float(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="logpush_env/PushT-v0")
    parser.add_argument("--steps", type=int, default=3000, help="single-env steps per measurement")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096], help="vector env copies (state)")
    parser.add_argument("--pixel-sizes", type=int, nargs="+", default=[64, 256, 1024], help="vector env copies (pixels)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--single-async", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.single_async:  # child process of async_dispatch_rate
        import jax

        jax.config.update("jax_cpu_enable_async_dispatch", True)
        print(best(lambda: single_env_rate(gym.make(args.env), args.steps), args.repeats))
        return

    rows, has_reference = [], True
    try:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        import gym_pusht  # noqa: F401
    except ImportError:
        has_reference = False
        print("gym-pusht is not installed (pip install -e .[bench]): no reference column")
    for obs_type in ("state", "pixels"):
        ours, reference = 0.0, 0.0
        steps = args.steps if obs_type == "state" else max(args.steps // 3, 100)
        for _ in range(args.repeats):  # alternate the two envs, keep the best of each
            ours = max(ours, single_env_rate(gym.make(args.env, obs_type=obs_type), steps))
            if has_reference:
                peer = gym.make("gym_pusht/PushT-v0", obs_type=obs_type)
                reference = max(reference, single_env_rate(peer, steps))
        reference = reference or None
        rows.append((f"{args.env} single (gymnasium.make)", obs_type, 1, ours, reference))
        if obs_type == "state":
            rate = async_dispatch_rate(args.env, args.steps, args.repeats)
            rows.append((f"{args.env} single, JAX async CPU dispatch", obs_type, 1, rate, reference))
        if reference:
            rows.append(("gym_pusht/PushT-v0 single", obs_type, 1, reference, reference))
        for n in args.sizes if obs_type == "state" else args.pixel_sizes:
            calls = max(10, min(500, (200_000 if obs_type == "state" else 40_000) // n))
            rate = best(lambda: vector_env_rate(args.env, n, calls, obs_type=obs_type), args.repeats)
            rows.append((f"{args.env} vector env", obs_type, n, rate, reference))

    print(f"\n{platform.processor() or platform.machine()}, {os.cpu_count()} cores; best of {args.repeats}\n")
    print("| env | obs | copies | steps/s |" + (" x gym-pusht (same obs) |" if has_reference else ""))
    print("|---|---|---:|---:|" + ("---:|" if has_reference else ""))
    for name, obs_type, n, rate, reference in rows:
        ratio = f" {rate / reference:.1f} |" if reference else ""
        print(f"| {name} | {obs_type} | {n} | {rate:,.0f} |{ratio}")


if __name__ == "__main__":
    main()
