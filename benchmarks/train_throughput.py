"""PPO training throughput: the batched SB3 adapter against SB3's DummyVecEnv over
single Gymnasium envs, same PPO preset (hyperparameters, copies, training reward), side by side.

    python benchmarks/train_throughput.py [--envs ID ...] [--n-envs K] [--timesteps N] [--hp KEY=VALUE ...]

Each run first trains one PPO update to compile the kernels, then times
``learn`` over ``--timesteps`` env steps, and within it PPO's updates; the rest is the
rollouts, whose speed-up is the adapter's own (the updates are the same work in both
runs).  torch uses one thread.
"""
from __future__ import annotations

import argparse
import time

import gymnasium as gym
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import logpush_env  # noqa: F401  (registers the ids)
from agents.rl.hyperparams import OWN_KEYS, hyperparams, parse_overrides
from agents.rl.vec_env import LogPushSB3VecEnv


def make_env(kind: str, env_id: str, n_envs: int, reward_type: str):
    if kind == "batched (adapter)":
        return LogPushSB3VecEnv(env_id, n_envs, seed=0, reward_type=reward_type)
    return DummyVecEnv([lambda: gym.make(env_id, reward_type=reward_type) for _ in range(n_envs)])


def timed_learn(kind: str, env_id: str, n_envs: int, timesteps: int, overrides: dict,
                algo: str = "ppo") -> tuple[float, float, int]:
    """(wall s, of which in the updates s, env steps) of ``algo``'s (ppo, sac) learn on
    ``timesteps`` steps after one warm-up update (SAC: after its ``learning_starts``); the
    rest of the wall time is the rollouts (env and policy forward passes)."""
    hp = hyperparams(algo, env_id, overrides)
    env = make_env(kind, env_id, n_envs, hp["reward_type"])
    env = VecNormalize(env, **hp["normalize"]) if hp["normalize"] else env
    model = {"ppo": PPO, "sac": SAC}[algo](hp["policy"], env, seed=0, device="cpu",
                                           **{k: v for k, v in hp.items() if k not in OWN_KEYS})
    model.learn(hp["n_steps"] * n_envs if algo == "ppo" else hp["learning_starts"] + n_envs)
    updates, train = [0.0], model.train

    def timed_train(*args, **kwargs):
        start = time.perf_counter()
        train(*args, **kwargs)
        updates[0] += time.perf_counter() - start

    model.train = timed_train
    done = model.num_timesteps
    start = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return time.perf_counter() - start, updates[0], model.num_timesteps - done


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["logpush_env/PushBox-v0", "logpush_env/PushT-v0"])
    parser.add_argument("--n-envs", type=int, default=64)
    parser.add_argument("--timesteps", type=int, default=3 * 4096 * 4)
    parser.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE",
                        help="override a PPO hyperparameter for both runs, e.g. batch_size=2048 (the preset before efe5275)")
    args = parser.parse_args(argv)
    overrides = parse_overrides(args.hp)
    torch.set_num_threads(1)
    if overrides:
        print(f"overrides: {overrides}")
    print(f"{'env id':28s} {'vec env':22s} {'copies':>6s} {'steps':>7s} {'wall s':>7s} {'updates s':>9s} "
          f"{'steps/s':>8s} {'speed-up':>8s} {'rollout speed-up':>16s}")
    for env_id in args.envs:
        base = None
        for kind in ("DummyVecEnv (single)", "batched (adapter)"):
            wall, updates, steps = timed_learn(kind, env_id, args.n_envs, args.timesteps, overrides)
            base = base or (wall, wall - updates)
            print(f"{env_id:28s} {kind:22s} {args.n_envs:6d} {steps:7d} {wall:7.1f} {updates:9.1f} {steps / wall:8.0f} "
                  f"{base[0] / wall:7.1f}x {base[1] / (wall - updates):15.1f}x", flush=True)


if __name__ == "__main__":
    main()
