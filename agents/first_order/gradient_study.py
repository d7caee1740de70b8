"""First-order against zeroth-order policy gradients through the smoothed step:
``logpush policy-gradients`` (Suh et al., ICML 2022, "Do differentiable simulators give
better policy gradients?", on this env).

For a fixed trained actor, M start states and M draws of its exploration noise, the return
of one window (``window_loss``'s objective without a critic: the mean over the window's
steps of the discounted dense reward) has two unbiased estimators of its policy gradient
(with respect to the actor's mean network; the log std is held fixed):

- first order (reparameterised): the exact gradient of each sample's return through the
  step's implicit gradients;
- zeroth order (likelihood ratio): (J_i - b_i) sum_t grad log pi(u_t | o_t), with the
  leave-one-out baseline b_i (the mean return of the other samples).

Per (rho, window) the study reports both means' norms, their per-sample variances (trace of
the covariance), the cosine between the two means and ``bias_z``: the squared distance of
the two means over its expected value if both estimated the same gradient (about 1 when
they agree within sampling error; much larger when the first-order one is biased).  As the
zeroth-order estimate of a trained (low-noise) actor is mostly noise, the first-order mean
is also checked against central differences of the M samples' mean return (same start
states and noise) along ``FD_DIRECTIONS`` random unit directions, with a step of
``FD_STEP`` times the network's parameter norm: ``fd_cosine`` (1: the gradient predicts
how a finite step changes the return) and ``fd_ratio`` (its projections' norm over the
differences').
"""
from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from tqdm import tqdm

from logpush_env.env import check_rho
from logpush_env.params import preset as preset_params
from logpush_env.registration import MAX_EPISODE_STEPS

from ..evaluation.figures import save_figure
from ..evaluation.suites import preset_of
from ..seed_sweep import positive_int
from .agent import FirstOrderAgent
from .hyperparams import hyperparams
from .iteration import Spec, TrainState, new_tasks, window_loss

RHOS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)  # N m
WINDOWS = (8, 16, 32, 64, 128)  # steps
QUICK = dict(rhos=(1e-2, 1e-5), windows=(4, 8), samples=16)
FD_DIRECTIONS = 8
FD_STEP = 0.01  # relative to the mean network's parameter norm
CSV_FILE = "policy_gradients.csv"
COLUMNS = ("rho", "window", "samples", "finite", "return_mean", "fo_norm", "zo_norm", "fo_var", "zo_var",
           "cosine", "bias_z", "fd_cosine", "fd_ratio", "fo_sample_norm_max", "seconds")


def _spec(env_id: str, window: int) -> Spec:
    """One copy, no critic, stochastic actions: the objective of one sample."""
    hp = hyperparams(env_id, dict(n_envs=1, window=window, critic_batches=1, wall_penalty=0.0))  # the return alone
    return Spec.create(preset_params(preset_of(env_id)), "apg", hp, MAX_EPISODE_STEPS)


def _mean_network(actor):
    """(the mean network's arrays, the rest): the differentiated part and the fixed one (the
    log std and the static fields)."""
    return eqx.partition(actor, eqx.tree_at(lambda a: a.log_std, jax.tree.map(eqx.is_array, actor), False))


def _one_copy(norm, env1, keys1) -> TrainState:
    """The rollout's start for one sample: env1 with leading shape (1,), keys1 (1, 2); the
    nominal model (the study randomises nothing)."""
    return TrainState(actor=None, critic=None, target=None, actor_opt=None, critic_opt=None, norm=norm,
                      env=env1, task_keys=keys1, elapsed=jnp.zeros(1, jnp.int32), key=None,
                      copy_values=jnp.zeros((1, 0)))


@eqx.filter_jit
def sample_gradients(agent_actor, norm, spec: Spec, env, task_keys, rho, noise):
    """Per sample i of M: (return J_i, first-order gradient (P,), score sum_t grad log pi (P,)).
    env: states with leading shape (M, 1); task_keys (M, 1, 2); noise (M, window, 1, 2)."""
    diff, static = _mean_network(agent_actor)

    def one(env1, keys1, noise1):
        state = _one_copy(norm, env1, keys1)

        def loss(d):
            return window_loss(eqx.combine(d, static), spec, state, rho, noise1)

        (value, (_, records)), grad = jax.value_and_grad(loss, has_aux=True)(diff)
        obs = records[0].reshape(-1, records[0].shape[-1])

        def log_prob_sum(d):  # sum_t log pi(u_t | o_t) up to terms free of the mean network
            actor = eqx.combine(d, static)
            return jnp.sum(noise1.reshape(-1, 2) / jnp.exp(actor.log_std) * actor.mean(norm(obs)))

        score = jax.grad(log_prob_sum)(diff)
        return -value, -ravel_pytree(grad)[0], ravel_pytree(score)[0]

    return jax.vmap(one)(env, task_keys, noise)


@eqx.filter_jit
def directional_differences(agent_actor, norm, spec: Spec, env, task_keys, rho, noise, directions, step):
    """Central differences (K,) of the M samples' mean return along unit ``directions`` (K, P)
    of the mean network's parameters, with parameter step ``step``; same arguments otherwise
    as ``sample_gradients``."""
    diff, static = _mean_network(agent_actor)
    flat, unravel = ravel_pytree(diff)

    def mean_return(theta):
        actor = eqx.combine(unravel(theta), static)
        values = jax.vmap(lambda e, k, n: window_loss(actor, spec, _one_copy(norm, e, k), rho, n)[0])(
            env, task_keys, noise)
        return -jnp.mean(values)

    def along(v):
        up, down = jax.vmap(mean_return)(jnp.stack([flat + step * v, flat - step * v]))  # one trace for both
        return (up - down) / (2 * step)

    return jax.lax.map(along, directions)


def mean_parameters(actor) -> jax.Array:
    """The mean network's parameters, flat (P,)."""
    return ravel_pytree(_mean_network(actor)[0])[0]


def estimator_stats(returns, first, score, directions, differences) -> dict:
    """The table's statistics from per-sample returns (M,), first-order gradients (M, P),
    scores (M, P), unit directions (K, P) and the mean return's differences along them (K,);
    samples with a non-finite return, gradient or score are dropped."""
    returns, first, score = (np.asarray(a, dtype=np.float64) for a in (returns, first, score))
    directions, differences = np.asarray(directions, np.float64), np.asarray(differences, np.float64)
    keep = np.isfinite(returns) & np.all(np.isfinite(first), axis=1) & np.all(np.isfinite(score), axis=1)
    m = int(keep.sum())
    if m < 2:
        return dict(samples=len(returns), finite=m, **{k: math.nan for k in COLUMNS[4:-1]})
    returns, first, score = returns[keep], first[keep], score[keep]
    baseline = (returns.sum() - returns) / (m - 1)
    zeroth = (returns - baseline)[:, None] * score
    fo_mean, zo_mean = first.mean(0), zeroth.mean(0)
    fo_var = float(np.sum(first.var(0, ddof=1)))
    zo_var = float(np.sum(zeroth.var(0, ddof=1)))
    denom = np.linalg.norm(fo_mean) * np.linalg.norm(zo_mean)
    projected = directions @ fo_mean
    fd_denom = np.linalg.norm(projected) * np.linalg.norm(differences)
    return dict(
        samples=len(keep), finite=m, return_mean=float(returns.mean()),
        fo_norm=float(np.linalg.norm(fo_mean)), zo_norm=float(np.linalg.norm(zo_mean)),
        fo_var=fo_var, zo_var=zo_var,
        cosine=float(fo_mean @ zo_mean / denom) if denom > 0 else math.nan,
        bias_z=float(np.sum((fo_mean - zo_mean) ** 2) / ((fo_var + zo_var) / m)),
        fd_cosine=float(projected @ differences / fd_denom) if fd_denom > 0 else math.nan,
        fd_ratio=float(np.linalg.norm(projected) / np.linalg.norm(differences)) if fd_denom > 0 else math.nan,
        fo_sample_norm_max=float(np.linalg.norm(first, axis=1).max()))


def run_study(model_dir, rhos=RHOS, windows=WINDOWS, samples: int = 256, seed: int = 0, progress: bool = True):
    """Rows (dicts with ``COLUMNS``) for every (rho, window) for the actor in ``model_dir``."""
    rhos = [check_rho(r) for r in rhos]
    windows = [positive_int("window", w) for w in windows]
    samples = positive_int("samples", samples)
    if samples < 2:
        raise ValueError(f"samples must be at least 2, got {samples!r}")
    agent = FirstOrderAgent.load(model_dir)
    k_tasks, k_noise, k_dirs = jax.random.split(jax.random.PRNGKey(seed), 3)
    theta = mean_parameters(agent.actor)
    step = FD_STEP * float(jnp.linalg.norm(theta))
    directions = jax.random.normal(k_dirs, (FD_DIRECTIONS, theta.size))
    directions = directions / jnp.linalg.norm(directions, axis=1, keepdims=True)
    rows = []
    bar = tqdm(total=len(rhos) * len(windows), unit="config", disable=not progress)
    for window in windows:
        spec = _spec(agent.env_id, window)
        keys, env = new_tasks(spec.params, spec.config, jax.random.split(k_tasks, samples))
        env = jax.tree.map(lambda a: a[:, None], env)
        noise = jax.random.normal(k_noise, (samples, window, 1, 2))
        for rho in rhos:
            tick = time.perf_counter()
            args = (agent.actor, agent.norm, spec, env, keys[:, None], jnp.asarray(rho), noise)
            returns, first, score = sample_gradients(*args)
            differences = directional_differences(*args, directions, step)
            rows.append(dict(rho=rho, window=window, **estimator_stats(returns, first, score, directions, differences),
                             seconds=time.perf_counter() - tick))
            bar.update(1)
            bar.set_postfix(rho=f"{rho:.0e}", window=window, bias_z=f"{rows[-1]['bias_z']:.3g}")
    bar.close()
    return rows


def plot_study(rows, path, title: str):
    """Three panels against the window, one line per rho: per-sample variance of both
    estimators, the first-order mean against central differences (``fd_cosine``), and the
    cosine between the first- and zeroth-order means."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    rhos = sorted({r["rho"] for r in rows}, reverse=True)
    windows = sorted({r["window"] for r in rows})
    for rho, color in zip(rhos, plt.cm.viridis(np.linspace(0, 0.9, len(rhos)))):
        sel = sorted((r for r in rows if r["rho"] == rho), key=lambda r: r["window"])
        w = [r["window"] for r in sel]
        axes[0].plot(w, [r["fo_var"] for r in sel], "-o", color=color, label=f"rho {rho:.0e}")
        axes[0].plot(w, [r["zo_var"] for r in sel], "--s", color=color, alpha=0.6)
        axes[1].plot(w, [r["fd_cosine"] for r in sel], "-o", color=color)
        axes[2].plot(w, [r["cosine"] for r in sel], "-o", color=color)
    axes[0].set(yscale="log", ylabel="per-sample variance (trace)", title="first order (solid), zeroth order (dashed)")
    axes[1].set(ylabel="cosine", ylim=(-1.05, 1.05),
                title=f"first-order mean vs differences ({FD_STEP:g} x |theta| steps)")
    axes[2].set(ylabel="cosine", ylim=(-1.05, 1.05), title="first-order mean vs zeroth-order mean")
    for ax in axes:
        ax.set(xscale="log", xlabel="window (steps)")
        ax.set_xticks(windows, [f"{w:g}" for w in windows])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    return save_figure(fig, path)


def _run(args) -> dict:
    spread = QUICK if args.quick else dict(rhos=RHOS, windows=WINDOWS, samples=args.samples)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows = run_study(args.model, seed=args.seed, progress=not args.no_progress, **spread)
    with (out / CSV_FILE).open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    name = Path(args.model).resolve().parent.name + "/" + Path(args.model).resolve().name
    plot_study(rows, out / "policy_gradients.png", f"policy gradients of {name} ({spread['samples']} samples)")
    summary = dict(model=name, seed=args.seed, wall_time_s=time.perf_counter() - start, rows=len(rows))
    (out / "policy_gradients.json").write_text(json.dumps(summary, indent=2))
    return summary


def add_subcommands(subparsers) -> None:
    """Add ``policy-gradients`` to an argparse subparsers object."""
    cmd = subparsers.add_parser("policy-gradients",
                                help="first- against zeroth-order policy gradients of a first-order run's actor, "
                                     "over rho and window length")
    cmd.add_argument("--model", required=True, help="a `logpush train --algo shac|apg` output directory")
    cmd.add_argument("--samples", type=int, default=256, help="start states x noise draws per point (256)")
    cmd.add_argument("--seed", type=int, default=0)
    cmd.add_argument("--quick", action="store_true", help="2 rhos, windows 4 and 8, 16 samples")
    cmd.add_argument("--out", default="logpush_out/policy_gradients")
    cmd.add_argument("--no-progress", action="store_true", help="no progress bar")
    cmd.set_defaults(func=_run)
