"""Vector-env steps per second with and without gym-pusht's arena walls (``walls=True``),
measured side by side in one run, at 4,096 copies by default, state observations.

    python benchmarks/walls_throughput.py [--envs logpush_env/PushTGym-v0 ...] [--num-envs 4096]
                                          [--calls 40] [--repeats 3]

Each measurement is repeated (alternating with and without walls) and the best rate kept
(shared machines are noisy); the ratio is taken between numbers of the same run.
"""
from __future__ import annotations

import argparse
import os
import platform

import gymnasium as gym
import numpy as np

import logpush_env  # noqa: F401  (registers the ids)


def rate(env, actions) -> float:
    """Steps per second (copies x calls) of ``env`` over ``actions`` (calls, num_envs, 2)."""
    import time

    start = time.perf_counter()
    for a in actions:
        env.step(a)
    return actions.shape[0] * actions.shape[1] / (time.perf_counter() - start)


def measure(env_id: str, num_envs: int, calls: int, repeats: int, seed: int = 0):
    """(steps/s without walls, with walls, the walls' rows per copy) for ``env_id``."""
    envs = {walls: gym.make_vec(env_id, num_envs=num_envs, walls=walls) for walls in (False, True)}
    actions = np.random.default_rng(seed).uniform(-1, 1, (calls, num_envs, 2))
    for env in envs.values():
        env.reset(seed=seed)
        for a in actions[:3]:  # compiles
            env.step(a)
    best = {False: 0.0, True: 0.0}
    for _ in range(repeats):
        for walls, env in envs.items():
            best[walls] = max(best[walls], rate(env, actions))
    rows = envs[True].unwrapped.params.n_rows - envs[False].unwrapped.params.n_rows
    for env in envs.values():
        env.close()
    return best[False], best[True], rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["logpush_env/PushTGym-v0", "logpush_env/PushT-v0"])
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--calls", type=int, default=40, help="vector-env steps per measurement")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, {args.num_envs} copies, "
          f"best of {args.repeats} x {args.calls} calls")
    print("| env | walls' rows | steps/s, no walls | steps/s, walls | ratio |")
    print("|---|---|---|---|---|")
    for env_id in args.envs:
        bare, walled, rows = measure(env_id, args.num_envs, args.calls, args.repeats)
        print(f"| {env_id} | {rows} | {bare:,.0f} | {walled:,.0f} | {walled / bare:.2f}x |")


if __name__ == "__main__":
    main()
