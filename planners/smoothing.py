"""The smoothing study: analytic smoothing (the barrier's rho, exact gradients) beside
randomized smoothing (Gaussian noise on the control of a near-hard model), after
Suh et al. (ICML 2022) and Pang et al. (T-RO 2023).

Gradients (box preset): the pusher stands ``GAP`` behind the box and is commanded
u = (0, u_y) toward it, so contact starts at u_y = GAP.  For each u_y it records the
block's displacement y_b' - y_b and its derivative d y_b' / d u_y

- analytic: the step at rho (implicit-function derivative), for each rho of the sweep;
- randomized, on the near-hard model (rho = ``HARD_RHO``) with w ~ N(0, sigma^2 I) on u:
  first order  E[d f(u + w) / du]              (mean of exact gradients),
  zeroth order E[(f(u + w) - f(u)) w_y] / sigma^2  (from samples of f alone),
  and the value E[f(u + w)];

and the estimators' variance against the number of samples at one state near contact
(stopping short of it) and one in contact.

Planning (box tasks of the test suite, executed in the env at ``HARD_RHO``, MPC): iLQR on
the model at each rho (from the heuristic push); iLQR from zero controls without the
approach term, so that only the contact model's gradients guide it, one round at a
starting rho then one at the execution rho (30 iterations in all); MPPI on the near-hard model at each noise level and on the
smoothed model (the env's default rho), IPOPT for reference: success, the final cost
(the task's terminal cost at the last state), planning time per episode.
"""
from __future__ import annotations

import csv
import time
from pathlib import Path

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from logpush_env.params import preset

from .factory import make_controller
from .cost import terminal_cost
from .ilqr import ILQROptions, dynamics
from .plan import task_goal

HARD_RHO = 1e-8  # N m: the near-hard model
GAP = 0.005  # m: pusher-box gap of the gradient study's state
BOX_ID = "logpush_env/PushBox-v0"
QUICK = dict(rhos=(1e-3, 1e-5, HARD_RHO), sigmas=(1e-3, 4e-3), u_points=41, samples=256, counts=(4, 16, 64),
             repeats=64, tasks=1, ilqr_rhos=(1e-3,), blind_rhos=(), noises=(0.5,), ipopt=False, max_steps=80)
FULL = dict(rhos=(1e-2, 1e-3, 1e-4, 1e-5, 1e-6, HARD_RHO), sigmas=(5e-4, 1e-3, 2e-3, 4e-3), u_points=121,
            samples=2000, counts=(1, 4, 16, 64, 256, 1024), repeats=256, tasks=8,
            ilqr_rhos=(1e-2, 1e-3, 1e-4, 1e-5, 1e-6, HARD_RHO), blind_rhos=(1e-2, 1e-3, 1e-4, 1e-6, HARD_RHO), noises=(0.1, 0.25, 0.5, 1.0), ipopt=True, max_steps=150)
HORIZON = 40
SWEEP_SIGMA = 2e-3  # m: the noise of the variance study
VARIANCE_STATES = {"near contact": GAP - 0.002, "in contact": GAP + 0.005}  # u_y, m


def gradient_state(params) -> np.ndarray:
    """The box at (0, -0.1) and the pusher ``GAP`` behind its lower face."""
    return np.array([0.0, -0.1 - 0.05 - params.pusher_radius - GAP, 0.0, -0.1])


CHUNK = 4096  # u_y values per call: one compiled shape


def _value_and_slope():
    """(p, q, u_y (n,)) -> (block displacement (n,) m, d y_b'/d u_y (n,)), on the step at
    ``p`` (its rho an argument), evaluated in chunks of one compiled size."""

    def one(p, q, uy):
        f = lambda uy: dynamics(p, q, jnp.stack([0.0 * uy, uy]), jnp.zeros(p.n_rows))[0][3] - q[3]  # noqa: E731
        return jax.value_and_grad(f)(uy)

    batched = jax.jit(jax.vmap(one, in_axes=(None, None, 0)))

    def run(p, q, uy):
        uy = np.asarray(uy, float).ravel()
        padded = np.concatenate([uy, np.zeros(-len(uy) % CHUNK)])
        parts = [batched(p, q, chunk) for chunk in padded.reshape(-1, CHUNK)]
        value, slope = (np.concatenate([np.asarray(part[i]) for part in parts])[: len(uy)] for i in (0, 1))
        return value, slope

    return run


VALUE_AND_SLOPE = _value_and_slope()


def gradient_rows(mode: dict, key):
    """Rows (method, rho, sigma, u_y, value, slope) of the gradient study."""
    params = preset("box")
    q = gradient_state(params)
    fn = VALUE_AND_SLOPE
    uy = np.linspace(-0.005, 0.015, mode["u_points"])
    rows = []
    for rho in mode["rhos"]:
        value, slope = fn(params.replace(rho=rho), q, uy)
        rows += [dict(method="analytic", rho=rho, sigma=0.0, u_y=u, value=float(v), slope=float(s))
                 for u, v, s in zip(uy, value, slope)]
    hard = params.replace(rho=HARD_RHO)
    for sigma in mode["sigmas"]:
        key, sub = jax.random.split(key)
        w = sigma * np.asarray(jax.random.normal(sub, (mode["samples"],)))
        value, slope = fn(hard, q, (uy[:, None] + w[None]).ravel())
        value, slope = np.asarray(value).reshape(len(uy), -1), np.asarray(slope).reshape(len(uy), -1)
        base, _ = fn(hard, q, uy)
        zeroth = ((value - np.asarray(base)[:, None]) * w[None]).mean(axis=1) / sigma**2
        for method, est in (("first order", slope.mean(axis=1)), ("zeroth order", zeroth)):
            rows += [dict(method=method, rho=HARD_RHO, sigma=sigma, u_y=u, value=float(v), slope=float(s))
                     for u, v, s in zip(uy, value.mean(axis=1), est)]
    return rows


def variance_rows(mode: dict, key):
    """Rows (state, estimator, sigma, samples, mean, variance) of d y_b'/d u_y estimated from
    ``samples`` draws, over ``repeats`` independent estimates."""
    params = preset("box")
    q = gradient_state(params)
    fn = VALUE_AND_SLOPE
    hard = params.replace(rho=HARD_RHO)
    rows = []
    for state, u in VARIANCE_STATES.items():
        base = float(fn(hard, q, np.array([u]))[0][0])
        for n in mode["counts"]:
            key, sub = jax.random.split(key)
            w = SWEEP_SIGMA * np.asarray(jax.random.normal(sub, (mode["repeats"], n)))
            value, slope = (np.asarray(a).reshape(w.shape) for a in fn(hard, q, (u + w).ravel()))
            estimates = {"first order": slope.mean(axis=1), "zeroth order": ((value - base) * w).mean(axis=1) / SWEEP_SIGMA**2}
            rows += [dict(state=state, estimator=name, sigma=SWEEP_SIGMA, samples=n, mean=float(e.mean()), variance=float(e.var()))
                     for name, e in estimates.items()]
    return rows


def planner_configs(mode: dict):
    """(label, controller name, model rho, options) of the planning study."""
    configs = []
    for rho in mode["ilqr_rhos"]:  # one round at the model rho: the effect of rho alone
        configs.append((f"iLQR rho={rho:g}", "ilqr", rho, dict(horizon=HORIZON, schedule=(rho,), final_rho=rho)))
    for rho in mode["blind_rhos"]:  # no heuristic guess, no approach term: only the contact model guides it
        iterations = dict(iterations=15, final_iterations=15) if rho > HARD_RHO else dict(final_iterations=30)
        configs.append((f"iLQR zero guess no approach {rho:g} -> {HARD_RHO:g}", "ilqr", rho,
                        dict(horizon=HORIZON, schedule=(rho,), final_rho=HARD_RHO, guess="zeros", w_approach=0.0, **iterations)))
    for noise in mode["noises"]:
        configs.append((f"MPPI near-hard noise={noise:g}", "mppi", HARD_RHO, dict(model_rho=HARD_RHO, noise=noise)))
    smooth = float(preset("box").rho)
    configs.append((f"MPPI smoothed rho={smooth:g} noise=0.5", "mppi", smooth, dict(model_rho=smooth, noise=0.5)))
    if mode["ipopt"]:
        configs.append(("IPOPT MPC (1e-3 -> 1e-8)", "ipopt", HARD_RHO,
                        dict(horizon=HORIZON, schedule=(1e-3, 1e-4, 1e-5, 1e-6), final_rho=HARD_RHO)))
    return configs


def planning_rows(mode: dict, progress=None):
    """Rows (planner, model_rho, task, success, final_cost, pos_error_mm, steps, plan_time_s):
    each controller on the same box tasks, executed in the env at ``HARD_RHO``."""
    env = gym.make(BOX_ID, rho=HARD_RHO)
    weights = ILQROptions().weights
    rows = []
    for label, name, model_rho, options in planner_configs(mode):
        controller = make_controller(name, env, **options)
        for task in range(mode["tasks"]):
            obs, info = env.reset(seed=1_000_000 + task)
            controller.reset()
            steps = 0
            for steps in range(1, mode["max_steps"] + 1):
                obs, _, terminated, truncated, info = env.step(controller.act(obs))
                if terminated or truncated:
                    break
            base = env.unwrapped
            q = base.q
            cost = float(terminal_cost(base.params, weights, q, task_goal(env, q)))
            rows.append(dict(planner=label, model_rho=model_rho, task=task, success=bool(info["is_success"]),
                             final_cost=cost, pos_error_mm=1e3 * float(info["pos_error"]), steps=steps,
                             plan_time_s=controller.planning_time_s))
            if progress:
                progress(rows[-1])
    env.close()
    return rows


def write_csv(path: Path, rows) -> Path:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def planning_summary(rows) -> list:
    """One row per planner: success, median final cost and planning time per episode."""
    out = []
    for label in dict.fromkeys(r["planner"] for r in rows):
        sel = [r for r in rows if r["planner"] == label]
        out.append(dict(planner=label, model_rho=sel[0]["model_rho"], tasks=len(sel), success=sum(r["success"] for r in sel),
                        final_cost_median=float(np.median([r["final_cost"] for r in sel])),
                        pos_error_mm_median=float(np.median([r["pos_error_mm"] for r in sel])),
                        plan_time_s_median=float(np.median([r["plan_time_s"] for r in sel]))))
    return out


def plot(out: Path, gradients, variances) -> Path:
    """smoothing_gradients.png: value and slope against u_y (analytic and randomized), and
    the estimators' variance against the number of samples."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len({r["rho"] for r in gradients if r["method"] == "analytic"})))
    for ax, field in zip(axes[:2], ("value", "slope")):
        for colour, rho in zip(colours, sorted({r["rho"] for r in gradients if r["method"] == "analytic"}, reverse=True)):
            sel = [r for r in gradients if r["method"] == "analytic" and r["rho"] == rho]
            ax.plot([1e3 * r["u_y"] for r in sel], [r[field] * (1e3 if field == "value" else 1) for r in sel],
                    color=colour, label=f"analytic rho={rho:g}")
        sigmas = sorted({r["sigma"] for r in gradients if r["method"] != "analytic"})
        reds = plt.cm.autumn(np.linspace(0, 0.8, len(sigmas)))
        for colour, sigma in zip(reds, sigmas):
            for method, style in (("first order", "--"), ("zeroth order", ":")):
                if field == "value" and method == "zeroth order":
                    continue
                sel = [r for r in gradients if r["method"] == method and r["sigma"] == sigma]
                name = "randomized" if field == "value" else method
                ax.plot([1e3 * r["u_y"] for r in sel], [r[field] * (1e3 if field == "value" else 1) for r in sel],
                        style, color=colour, label=f"{name} sigma={1e3 * sigma:g} mm")
        ax.axvline(1e3 * GAP, color="grey", lw=0.5)
        ax.set_xlabel("commanded u_y (mm); contact at the grey line")
    axes[0].set_ylabel("block displacement (mm)")
    axes[1].set_ylabel("d y_block' / d u_y")
    axes[0].set_title("smoothed dynamics")
    axes[1].set_title(f"gradient: analytic vs randomized (rho={HARD_RHO:g})")
    axes[1].legend(fontsize=6, ncol=2)
    for state, marker in zip(VARIANCE_STATES, ("o", "s")):
        for method, style in (("first order", "-"), ("zeroth order", "--")):
            sel = [r for r in variances if r["state"] == state and r["estimator"] == method]
            axes[2].loglog([r["samples"] for r in sel], [max(r["variance"], 1e-12) for r in sel], style, marker=marker,
                           label=f"{method}, {state}")
    axes[2].set_xlabel("samples")
    axes[2].set_ylabel("estimator variance")
    axes[2].set_title(f"variance, sigma={1e3 * SWEEP_SIGMA:g} mm")
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    path = out / "smoothing_gradients.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_planning(out: Path, summary) -> Path:
    """smoothing_planning.png: success and planning time per planner."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 0.45 * len(summary) + 1.5))
    labels = [r["planner"] for r in summary]
    y = np.arange(len(summary))
    axes[0].barh(y, [r["success"] / r["tasks"] for r in summary], color="tab:green")
    for i, r in enumerate(summary):
        axes[0].text(r["success"] / r["tasks"], i, f" {r['success']}/{r['tasks']}", va="center", fontsize=8)
    axes[0].set_xlim(0, 1.15)
    axes[0].set_xlabel(f"success rate (executed at rho={HARD_RHO:g})")
    axes[1].barh(y, [r["plan_time_s_median"] for r in summary], color="tab:blue")
    axes[1].set_xlabel("planning time per episode, s (median)")
    for ax in axes:
        ax.set_yticks(y)
        ax.set_yticklabels(labels if ax is axes[0] else [], fontsize=8)
        ax.invert_yaxis()
    fig.tight_layout()
    path = out / "smoothing_planning.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_study(out, quick: bool = False, seed: int = 0, progress=None) -> dict:
    """Run the study, write CSVs and PNGs into ``out``; returns the planning summary and paths."""
    mode = QUICK if quick else FULL
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    key = jax.random.PRNGKey(seed)
    k_grad, k_var = jax.random.split(key)
    tic = time.perf_counter()
    gradients = gradient_rows(mode, k_grad)
    variances = variance_rows(mode, k_var)
    gradient_s = time.perf_counter() - tic
    planning = planning_rows(mode, progress)
    summary = planning_summary(planning)
    files = {
        "gradients": write_csv(out / "gradients.csv", gradients),
        "variance": write_csv(out / "variance.csv", variances),
        "planning": write_csv(out / "planning.csv", planning),
        "planning_summary": write_csv(out / "planning_summary.csv", summary),
        "gradients_png": plot(out, gradients, variances),
        "planning_png": plot_planning(out, summary),
    }
    return {"quick": quick, "gradient_study_s": round(gradient_s, 2), "wall_time_s": round(time.perf_counter() - tic, 2),
            "summary": summary, "files": {k: str(v) for k, v in files.items()}}

