"""The bridge's cost over gym-pusht's own step, side by side.

    python benchmarks/gym_pusht_bridge.py [--steps 3000] [--repeats 3]

The bridge (``logpush_env.gym_pusht.GymPushTEnv``, state observations) runs random actions from
gym-pusht's seeded resets; gym-pusht's own ``PushTEnv.step`` (unwrapped, state observations)
then replays the very targets the bridge sent, from the same resets, so both do the same physics.
Best of ``--repeats`` alternating runs each; prints a table with the ratio.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import logpush_env  # noqa: F401
from logpush_env.gym_pusht import GymPushTEnv

EPISODE = 300


def bridge_run(env, actions):
    """Steps/s of the bridge over ``actions`` (n, 2), and the targets it sent to gym-pusht."""
    targets, sent = [], env.world.step

    def recording(target):
        targets.append(np.array(target))
        return sent(target)

    env.world.step = recording
    start = time.perf_counter()
    for k, action in enumerate(actions):
        if k % EPISODE == 0:
            env.reset(seed=k // EPISODE)
        env.step(action)
    elapsed = time.perf_counter() - start
    env.world.step = sent
    return len(actions) / elapsed, targets


def world_run(world, targets):
    start = time.perf_counter()
    for k, target in enumerate(targets):
        if k % EPISODE == 0:
            world.reset(seed=k // EPISODE)
        world.step(target)
    return len(targets) / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    from gym_pusht.envs.pusht import PushTEnv

    env, world = GymPushTEnv(), PushTEnv(obs_type="state")
    actions = np.random.default_rng(0).uniform(-1, 1, (args.steps, 2))
    bridge, own = [], []
    for _ in range(args.repeats):
        rate, targets = bridge_run(env, actions)
        bridge.append(rate)
        own.append(world_run(world, targets))
    b, g = max(bridge), max(own)
    print("| env | steps/s (best of %d) | time per step, us |\n|---|---:|---:|" % args.repeats)
    print(f"| gym-pusht PushTEnv.step (state) | {g:,.0f} | {1e6 / g:.0f} |")
    print(f"| LogPush bridge GymPushTEnv.step (state) | {b:,.0f} | {1e6 / b:.0f} |")
    print(f"\nbridge / gym-pusht time per step: {g / b:.3f}")


if __name__ == "__main__":
    main()
