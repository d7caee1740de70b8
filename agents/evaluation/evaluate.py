"""Evaluation of a controller on a seeded task suite: deterministic policy, one row
per task, a summary and a CSV."""
from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from logpush_env.registration import HARD_ID
from logpush_env.vector_env import TASK_KEYS, make_batched

from .runs import seed_dirs
from .suites import Suite, base_preset, get_suite, preset_of, standard_suite

DEFAULT_OUT = Path("logpush_out/eval")  # evaluation outputs, per model directory
SUCCESS_THRESHOLD = 0.95  # gym-pusht's coverage line (its reward is clip(coverage / 0.95, 0, 1))
ROW_KEYS = ("seed", "success", "steps_to_success", "steps", "return", "final_coverage", "final_pos_error",
            "final_angle_error", "max_coverage")


def run_suite(agent, suite: Suite, rho=None, progress: bool = False, success_threshold: float | None = None,
              randomise=None, substeps: int = 1) -> list[dict]:
    """Run ``agent`` (``reset()``, ``act(obs) -> action``) once on every task of ``suite``
    at ``rho`` (N m; the suite's, else the env's); episodes succeed and end at coverage
    ``success_threshold`` (None: the env's 0.95); ``randomise``: each task's model drawn from
    these ranges (``logpush_env.randomisation``), the same draws on every call (seeded by the
    tasks' seeds); ``substeps``: the model's (``ModelParams``).  Agents with ``batched = True`` get all
    tasks at once (obs (N, n_obs)), others one task at a time (obs (n_obs,)); observations
    are of the agent's ``obs_type`` (``state`` when it has none).
    Rows: ROW_KEYS (errors in m and rad; steps_to_success is None on failure; max_coverage:
    the largest coverage over the episode's steps).  On the hard env (``HARD_ID``) each task
    is ``hard_tasks.make_task`` of its seed, in its kind's world (``_run_hard``)."""
    seeds = list(suite.seeds)
    size = len(seeds) if getattr(agent, "batched", False) else 1
    rho = suite.rho if rho is None else rho
    if suite.env_id == HARD_ID:
        return _run_hard(agent, suite, size, rho, progress, success_threshold, randomise, substeps)
    rows = []
    with tqdm(total=len(seeds), desc=suite.name, unit="task", disable=not progress) as bar:
        for j in range(0, len(seeds), size):
            chunk = seeds[j : j + size]
            if chunk != list(range(chunk[0], chunk[0] + len(chunk))):
                raise ValueError(f"batched evaluation needs consecutive seeds, got {chunk!r}")
            env = make_batched(preset_of(suite.env_id), len(chunk), rho=rho,
                               obs_type=getattr(agent, "obs_type", "state"), randomise=randomise,
                               randomise_seed=chunk[0], substeps=substeps,
                               **({} if success_threshold is None else {"success_threshold": success_threshold}))
            env.seed(chunk[0])
            rows += _rollout(agent, env, chunk, bar)
    return rows


def _run_hard(agent, suite: Suite, size: int, rho, progress: bool, success_threshold, randomise,
              substeps: int) -> list[dict]:
    """``run_suite`` on the hard tasks of ``suite.seeds``: per kind, batches of ``size`` copies
    started at their tasks (``hard_batch``); rows in the suite's order."""
    from logpush_env.hard_tasks import make_task
    from logpush_env.params import preset as preset_params

    base = preset_params(base_preset(suite.env_id), substeps=substeps, **({} if rho is None else {"rho": rho}))
    tasks = [make_task(seed, base) for seed in suite.seeds]
    rows = {}
    with tqdm(total=len(tasks), desc=suite.name, unit="task", disable=not progress) as bar:
        for kind in dict.fromkeys(t.kind for t in tasks):
            of_kind = [t for t in tasks if t.kind == kind]
            for j in range(0, len(of_kind), size):
                chunk = of_kind[j : j + size]
                env, obs = hard_batch(chunk, getattr(agent, "obs_type", "state"), success_threshold, randomise)
                for row in _rollout(agent, env, [t.seed for t in chunk], bar, obs):
                    rows[row["seed"]] = row
    return [rows[seed] for seed in suite.seeds]


def hard_batch(tasks, obs_type: str = "state", success_threshold: float | None = None, randomise=None):
    """A ``BatchedEnv`` of hard tasks of one kind (``hard_tasks.HardTask``s, one world), each copy
    at its task's start and goal, as ``gym.make(HARD_ID)`` after ``reset(seed=task.seed)`` (the
    goal observed): (env, first observations)."""
    import jax

    from logpush_env import functional as F
    from logpush_env.randomisation import draw
    from logpush_env.vector_env import BatchedEnv

    if len({t.params for t in tasks}) != 1:
        raise ValueError(f"a batch of hard tasks needs one world, got kinds {sorted({t.kind for t in tasks})}")
    config = F.Config(random_goal=True, **({} if success_threshold is None else {"success_threshold": success_threshold}))
    env = BatchedEnv(tasks[0].params, config, len(tasks), obs_type=obs_type, randomise=randomise,
                     randomise_seed=tasks[0].seed)
    env.seed(tasks[0].seed)
    if env.ranges:
        env.copy_vectors = draw(env.vector, env.ranges, env.randomiser, len(tasks))
    q0, goal = np.stack([t.q0 for t in tasks]), np.stack([t.goal for t in tasks])
    states, rows, extra = jax.vmap(env.kernel.restart, in_axes=(None, 0, 0))(env.vector, q0, goal)
    env.states, env.elapsed[:] = states, 0
    return env, env._observations(np.asarray(rows)[:, : env.layout.n_obs], extra, states)


def _rollout(agent, env, seeds, bar, obs=None) -> list[dict]:
    """The episodes of ``env``'s copies (reset here unless their first observations ``obs`` are given)."""
    if obs is None:
        obs, _ = env.reset()
    agent.reset()
    n = env.num_envs
    done, steps, ret = np.zeros(n, bool), np.zeros(n, np.int64), np.zeros(n)
    final = {k: np.zeros(n) for k in TASK_KEYS}
    best = np.zeros(n)  # the largest coverage so far
    while not done.all():
        actions = agent.act(obs) if getattr(agent, "batched", False) else agent.act(obs[0])[None]
        out = env.step(np.asarray(actions).reshape(n, 2))
        live = ~done
        ret[live] += out["reward"][live]
        steps[live] = env.elapsed[live]
        for k in TASK_KEYS:
            final[k][live] = out[k][live]
        best[live] = np.maximum(best[live], out["coverage"][live])
        ended = live & (out["terminated"] | out["truncated"])
        done |= ended
        bar.update(int(ended.sum()))
        obs = out["obs"]
    success = final["is_success"] > 0.5
    return [
        {
            "seed": seed,
            "success": bool(success[i]),
            "steps_to_success": int(steps[i]) if success[i] else None,
            "steps": int(steps[i]),
            "return": float(ret[i]),
            "final_coverage": float(final["coverage"][i]),
            "final_pos_error": float(final["pos_error"][i]),
            "final_angle_error": float(final["angle_error"][i]),
            "max_coverage": float(best[i]),
        }
        for i, seed in enumerate(seeds)
    ]


def max_reward(max_coverage: float) -> float:
    """gym-pusht's reward at the episode's best coverage, Diffusion Policy's push-T score of an
    episode: clip(coverage / 0.95, 0, 1)."""
    return float(np.clip(max_coverage / SUCCESS_THRESHOLD, 0.0, 1.0))


def summarize(rows: list[dict]) -> dict:
    """Success rate, means of the final coverage and errors, mean steps to success (successes only)."""
    to_success = [r["steps_to_success"] for r in rows if r["success"]]
    return {
        "n_tasks": len(rows),
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "final_coverage_mean": float(np.mean([r["final_coverage"] for r in rows])),
        "final_pos_error_mean_m": float(np.mean([r["final_pos_error"] for r in rows])),
        "final_angle_error_mean_rad": float(np.mean([r["final_angle_error"] for r in rows])),
        "steps_to_success_mean": float(np.mean(to_success)) if to_success else None,
        "return_mean": float(np.mean([r["return"] for r in rows])),
    }


def write_csv(rows: list[dict], path, keys=ROW_KEYS) -> Path:
    """One line per task (or episode), columns ``keys``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    return path


def evaluate_agent(agent, suite: str | None = None, n_tasks: int | None = None, rho=None, progress: bool = True,
                   substeps: int = 1):
    """Run a loaded agent (one with ``env_id`` and ``rho``) on ``suite`` (default: its env's test
    suite) at ``rho`` (N m; default: the agent's) with ``substeps`` (``ModelParams``): (suite,
    rho, rows, wall time s)."""
    chosen = (standard_suite(agent.env_id, "test", n_tasks, getattr(agent, "hard_kind", None)) if suite is None
              else get_suite(suite, n_tasks))
    rho = agent.rho if rho is None else rho
    start = time.perf_counter()
    rows = run_suite(agent, chosen, rho=rho, progress=progress, substeps=substeps)
    return chosen, rho, rows, time.perf_counter() - start


def evaluate_model(model_dir, load, suite: str | None = None, n_tasks: int | None = None, rho=None, out=None,
                   progress: bool = True, executor: str = "local", workers: int | None = None,
                   address: str | None = None, substeps: int = 1) -> dict:
    """Evaluate the model saved in ``model_dir`` (``load(model_dir)`` gives the agent: a
    module-level function, so that executor workers can run it) on ``suite`` (default: the
    test suite of its env) at ``rho`` (default: the rho it was trained for) with ``substeps``
    (``ModelParams``; more than 1 with a small rho is the near-hard check); writes the
    per-task CSV ``eval_<preset>_<split>.csv`` into ``out`` (default
    ``logpush_out/eval/<model dir name>``, never into the model directory unless asked) and
    returns the summary, with the success rate's 95% bootstrap interval over tasks and
    Diffusion Policy's score (the mean of clip(max coverage / 0.95, 0, 1)).  On a sweep
    directory (``seed_<k>/`` runs) see ``evaluate_sweep``."""
    out = Path(out) if out is not None else DEFAULT_OUT / Path(model_dir).resolve().name
    runs = seed_dirs(model_dir)
    if runs:
        return evaluate_sweep(model_dir, load, runs, suite, n_tasks, rho, out, progress, executor, workers, address,
                              substeps)
    from .statistics import interval_estimates

    agent = load(model_dir)
    chosen, rho, rows, wall = evaluate_agent(agent, suite, n_tasks, rho, progress, substeps)
    path = write_csv(rows, out / f"eval_{chosen.name.replace('/', '_')}.csv")
    success = interval_estimates({"success": [[float(r["success"])] for r in rows]})["success"]
    acting = ({"acting_ms_per_env_step": 1e3 * agent.acting_time_s / max(agent.acted_steps, 1)}
              if hasattr(agent, "acted_steps") else {})  # the agents that time their own acting
    return {"model": str(model_dir), "iterate": getattr(agent, "iterate", "last"), "suite": chosen.name,
            "env_id": chosen.env_id, "rho": rho, "substeps": substeps, **summarize(rows),
            "success_rate_ci95": success["mean_ci"],
            "dp_score": float(np.mean([max_reward(r["max_coverage"]) for r in rows])),
            **acting, "wall_time_s": wall, "csv": str(path)}


def evaluate_sweep(model_dir, load, runs, suite, n_tasks, rho, out: Path, progress: bool, executor: str = "local",
                   workers: int | None = None, address: str | None = None, substeps: int = 1) -> dict:
    """Every seed's run in ``runs`` on the same suite (each one a job of ``executor``, its CSV
    in ``out/seed_<k>/``), aggregated over seeds: IQM and mean success with 95% stratified
    bootstrap intervals (``agents.evaluation.statistics``), ``out/summary.json`` and
    ``out/performance_profile.png``."""
    from ..executor import run_jobs
    from .statistics import interval_estimates, plot_performance_profiles

    jobs = [dict(model_dir=str(run), load=load, suite=suite, n_tasks=n_tasks, rho=rho, out=str(out / run.name), progress=False,
                 substeps=substeps) for run in runs]
    per_seed = run_jobs(evaluate_model, jobs, executor=executor, workers=workers, address=address,
                        progress=progress, desc=f"evaluate {Path(model_dir).name}")
    name = Path(model_dir).resolve().name
    success = [[r["success_rate"]] for r in per_seed]
    summary = {"model": str(model_dir), "suite": per_seed[0]["suite"], "env_id": per_seed[0]["env_id"],
               "rho": per_seed[0]["rho"], "substeps": substeps, "seeds": [int(run.name.split("_")[-1]) for run in runs],
               "per_seed": per_seed, "success_rate": interval_estimates({name: success})[name]}
    out.mkdir(parents=True, exist_ok=True)
    summary["performance_profile"] = str(plot_performance_profiles({name: success}, out / "performance_profile.png",
                                                                   title=summary["suite"]))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
