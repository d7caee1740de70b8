"""The cost of an off-policy update: SAC, TQC and CrossQ (sb3-contrib) at several critic widths,
side by side in one run, on push-T's batched adapter.

    python benchmarks/offpolicy_updates.py [--updates N] [--batch-size B] [--n-envs K]

Each agent fills its buffer with ``--n-envs`` x 64 random steps, then learns with one
gradient step per env step (``gradient_steps`` = ``--n-envs`` per step of all copies:
the update-to-data ratio of 1 that SAC, TQC and CrossQ are published with) for ``--updates``
updates; the table gives updates/s (env stepping included, a small share at this ratio)
and the hours that 1M env steps at that ratio would take.  torch on one thread.
"""
from __future__ import annotations

import argparse
import time

import torch

from agents.rl.hyperparams import algorithm_class
from agents.rl.vec_env import LogPushSB3VecEnv

# (label, algo, policy_kwargs): the SB3 presets' 64x64, the common 256x256, CrossQ's own default critic
AGENTS = [
    ("SAC 64x64", "sac", dict(net_arch=[64, 64])),
    ("SAC 256x256", "sac", dict(net_arch=[256, 256])),
    ("TQC 256x256", "tqc", dict(net_arch=[256, 256])),
    ("CrossQ 256x256", "crossq", dict(net_arch=dict(pi=[256, 256], qf=[256, 256]))),
    ("CrossQ, critic 1024x1024", "crossq", dict(net_arch=dict(pi=[256, 256], qf=[1024, 1024]))),
]


def updates_per_s(algo: str, policy_kwargs: dict, updates: int, batch_size: int, n_envs: int) -> float:
    env = LogPushSB3VecEnv("logpush_env/PushT-v0", n_envs, seed=0, reward_type="progress")
    warmup = 64 * n_envs
    model = algorithm_class(algo)("MlpPolicy", env, learning_starts=warmup, batch_size=batch_size,
                                  gradient_steps=n_envs, train_freq=1, seed=0, device="cpu",
                                  policy_kwargs=policy_kwargs)
    model.learn(warmup + n_envs)  # fills the buffer, compiles the env, first update
    start = time.perf_counter()
    model.learn(updates, reset_num_timesteps=False)
    return updates / (time.perf_counter() - start)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=1024)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--n-envs", type=int, default=16)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print(f"| agent | updates/s (batch {args.batch_size}) | hours per 1M env steps at 1 update per step |")
    print("|---|---|---|")
    for label, algo, policy_kwargs in AGENTS:
        rate = updates_per_s(algo, policy_kwargs, args.updates, args.batch_size, args.n_envs)
        print(f"| {label} | {rate:.0f} | {1e6 / rate / 3600:.1f} |", flush=True)


if __name__ == "__main__":
    main()
