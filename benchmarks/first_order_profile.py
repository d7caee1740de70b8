"""Where a first-order training iteration spends its time: the physics' forward pass over a
window, its backward pass (the implicit-function gradients), and the networks (actor, critic
fits, Adam).

The physics alone is timed with the window loss of a 1-unit actor and no critic (network
cost nil): its forward pass, then its value and gradient; the full SHAC and APG iterations
with the default networks give the rest.  Times per iteration (n_envs x window env steps),
medians of ``--repeats`` calls after a compile, taken in turn.

    nice -n 5 python benchmarks/first_order_profile.py --env logpush_env/PushBox-v0
"""
from __future__ import annotations

import argparse
import functools
import statistics
import time

import equinox as eqx
import jax
import jax.numpy as jnp

import logpush_env  # noqa: F401  (float64)
from agents.evaluation.suites import preset_of
from agents.first_order.hyperparams import hyperparams
from agents.first_order.iteration import Spec, init_state, iteration, window_loss
from logpush_env.params import preset
from logpush_env.registration import MAX_EPISODE_STEPS


def median_times(fns: dict, repeats: int) -> dict:
    """Median wall time (s) of each ``fn()`` after one untimed call (the compile), the calls
    taken in turn so that a changing load on the machine weighs on all of them alike."""
    for fn in fns.values():
        jax.block_until_ready(fn())
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            jax.block_until_ready(fn())
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="logpush_env/PushBox-v0")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--rho", type=float, default=1e-4)
    args = parser.parse_args()
    params = preset(preset_of(args.env))
    hp = hyperparams(args.env)
    rho = jnp.asarray(args.rho)
    bare = Spec.create(params, "apg", {**hp, "hidden": (1,)}, MAX_EPISODE_STEPS)
    state = init_state(bare, jnp.asarray(0))
    noise = jnp.zeros((bare.window, bare.n_envs, 2))
    forward = eqx.filter_jit(window_loss)
    both = eqx.filter_jit(eqx.filter_value_and_grad(window_loss, has_aux=True))
    fns = {"forward": lambda: forward(state.actor, bare, state, rho, noise)[0],
           "both": lambda: both(state.actor, bare, state, rho, noise)[0][0]}

    def one_iteration(spec, full):
        return iteration(spec, full, rho)[1]["actor_loss"]

    for algo in ("apg", "shac"):
        spec = Spec.create(params, algo, hp, MAX_EPISODE_STEPS)
        fns[algo] = functools.partial(one_iteration, spec, init_state(spec, jnp.asarray(0)))
    t = median_times(fns, args.repeats)
    rows = [("physics forward (window rollout)", t["forward"]),
            ("physics backward (implicit gradients)", t["both"] - t["forward"])]
    for algo in ("apg", "shac"):
        rows.append((f"{algo}: networks, critic, Adam (rest)", t[algo] - t["both"]))
        rows.append((f"{algo}: whole iteration", t[algo]))
    steps = hp["n_envs"] * hp["window"]
    print(f"{args.env}, {hp['n_envs']} copies x {hp['window']} steps = {steps} env steps per iteration, "
          f"rho {args.rho:g} N m, actor {hp['hidden']}, critic {hp['critic_hidden']} x {hp['critic_iters']} epochs")
    print(f"{'part':42s} {'ms/iter':>9s} {'us/step':>9s}")
    for name, seconds in rows:
        print(f"{name:42s} {1e3 * seconds:9.1f} {1e6 * seconds / steps:9.2f}")


if __name__ == "__main__":
    main()
