"""Model-free training throughput, side by side in one run: PPO and SAC compiled with the env
(rejax, ``logpush train --backend rejax``) against SB3's (the batched adapter, torch on one
thread), each with its own push-T settings, and the env alone at the compiled PPO's copies.

    python benchmarks/compiled_rl_throughput.py [--env ID] [--iterations N] [--sb3-timesteps N]

Every row is timed after a first call that compiles (or warms) it; SAC's rows after their
replay buffers' fill, where the updates begin.  For the compiled PPO,
"rollout s" is rejax's ``collect_trajectories`` alone (a second row runs it with SB3's
push-T updates: 256 x 256 networks, 10 epochs of 16 minibatches) (the env and the policy's forward
pass), the rest of the iteration its GAE and epochs of updates; for SB3 "updates s" is PPO's
``train`` (the rest is its rollouts).  The device is JAX's default.
"""
from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import torch

from agents.compiled_rl.agent import init_state, make_algo, make_env
from agents.compiled_rl.hyperparams import hyperparams
from agents.compiled_rl.train import steps_per_iteration
from train_throughput import timed_learn


def timed(fn, *args) -> float:
    """Seconds of ``fn(*args)`` after one call that compiles it."""
    jax.block_until_ready(fn(*args))
    start = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return time.perf_counter() - start


SB3_PPO_SETTINGS = dict(hidden=(256, 256), num_epochs=10, num_minibatches=16)  # SB3's push-T preset's updates


def compiled(algo_name: str, env_id: str, iterations: int, overrides=None) -> dict:
    """Wall seconds and env steps of ``iterations`` compiled iterations, and of their rollouts."""
    hp = hyperparams(algo_name, env_id, overrides)
    algo = make_algo(algo_name, make_env(env_id, hp), hp)
    ts = init_state(algo, 0, hp.get("log_std_init"))
    if algo_name == "sac":  # past the replay buffer's fill, where the updates begin
        fill = -(-hp["fill_buffer"] // hp["n_envs"])
        ts = jax.jit(lambda t: jax.lax.fori_loop(0, fill, lambda _, s: algo.train_iteration(s), t))(ts)
    run = jax.jit(lambda t: jax.lax.fori_loop(0, iterations, lambda _, s: algo.train_iteration(s), t))
    wall = timed(run, ts)
    rollout = None
    if algo_name == "ppo":
        collect = jax.jit(lambda t: jax.lax.fori_loop(0, iterations, lambda _, s: algo.collect_trajectories(s)[0], t))
        rollout = timed(collect, ts)
    return dict(copies=hp["n_envs"], steps=iterations * steps_per_iteration(algo_name, hp), wall=wall, part=rollout)


def env_alone(env_id: str, copies: int, steps: int) -> dict:
    """Wall seconds of ``steps`` batched steps of the gymnax env with random actions (autoreset)."""
    env = make_env(env_id, hyperparams("ppo", env_id))
    params = env.default_params
    keys = jax.random.split(jax.random.PRNGKey(0), copies)
    _, states = jax.vmap(env.reset, (0, None))(keys, params)

    def body(carry, key):
        states = carry
        actions = jax.random.uniform(key, (copies, 2), minval=-1.0, maxval=1.0)
        _, states, reward, _, _ = jax.vmap(env.step, (0, 0, 0, None))(jax.random.split(key, copies), states,
                                                                       actions, params)
        return states, reward.sum()

    run = jax.jit(lambda s: jax.lax.scan(body, s, jax.random.split(jax.random.PRNGKey(1), steps // copies)))
    return dict(copies=copies, steps=steps // copies * copies, wall=timed(run, states), part=None)


def sb3(algo_name: str, env_id: str, timesteps: int) -> dict:
    """SB3's ``algo_name`` on the batched adapter with its push-T preset (``timed_learn``)."""
    from agents.rl.hyperparams import hyperparams as sb3_hyperparams

    copies = sb3_hyperparams(algo_name, env_id)["n_envs"]
    wall, updates, steps = timed_learn("batched (adapter)", env_id, copies, timesteps, {}, algo_name)
    return dict(copies=copies, steps=steps, wall=wall, part=wall - updates)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="logpush_env/PushT-v0")
    parser.add_argument("--iterations", type=int, default=30, help="compiled PPO iterations (of 8,192 steps)")
    parser.add_argument("--sb3-timesteps", type=int, default=3 * 8192, help="SB3 PPO's timed steps (SAC: a tenth)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print(f"device: {jax.devices()[0].device_kind} ({jax.default_backend()}), env {args.env}")
    rows = [("PPO, rejax (compiled)", compiled("ppo", args.env, args.iterations)),
            ("PPO, rejax, SB3's updates", compiled("ppo", args.env, args.iterations // 3, SB3_PPO_SETTINGS)),
            ("PPO, SB3 (batched adapter)", sb3("ppo", args.env, args.sb3_timesteps)),
            ("SAC, rejax (compiled)", compiled("sac", args.env, args.iterations * 8)),
            ("SAC, SB3 (batched adapter)", sb3("sac", args.env, args.sb3_timesteps // 10)),
            ("env alone, random actions", env_alone(args.env, hyperparams("ppo", args.env)["n_envs"],
                                                    args.iterations * 8192))]
    base = rows[2][1]["steps"] / rows[2][1]["wall"]
    print(f"{'learner':28s} {'copies':>6s} {'env steps':>9s} {'wall s':>7s} {'rollout s':>9s} {'steps/s':>8s} "
          f"{'x SB3 PPO':>9s}")
    for name, r in rows:
        part = f"{r['part']:9.2f}" if r["part"] is not None else f"{'-':>9s}"
        rate = r["steps"] / r["wall"]
        print(f"{name:28s} {r['copies']:6d} {r['steps']:9d} {r['wall']:7.2f} {part} {rate:8.0f} {rate / base:8.1f}x",
              flush=True)


if __name__ == "__main__":
    main()
