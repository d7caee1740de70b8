"""Several seeds of one training setting as independent jobs of the executor, for every
learner: ``DIR/seed_<k>/`` run directories (each an ordinary ``logpush train`` output) and
``DIR/sweep.json`` (the settings and each run's summary).  The learners' own ``sweep``
functions (``agents.rl.sweep``, ``agents.first_order.sweep``) check their arguments and
call ``run_seeds`` with their ``train``."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .evaluation.runs import SEED_PREFIX, SWEEP_FILE
from .executor import check_executor, run_jobs


def positive_int(name: str, value) -> int:
    """``value`` as an int; a ValueError names it unless it is an integer > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_seeds(seeds) -> list[int]:
    """The seeds as a list of distinct ints; a ValueError names an empty, non-integer or
    repeated seed list."""
    seeds = list(seeds if seeds is not None else ())
    if not seeds:
        raise ValueError(f"a sweep needs at least one seed, got {seeds!r}")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise ValueError(f"seeds must be integers >= 0, got {s!r} in {seeds!r}")
    repeated = sorted({int(s) for s in seeds if seeds.count(s) > 1})
    if repeated:
        raise ValueError(f"seeds must be distinct, got {repeated} more than once in {seeds!r}")
    return [int(s) for s in seeds]


def run_seeds(train_fn, algo: str, env_id: str, timesteps: int, out, seeds, executor: str = "local",
              workers: int | None = None, address: str | None = None, progress: bool = True, **train_kwargs) -> dict:
    """The sweep of any learner whose module-level ``train_fn`` takes ``train``'s first
    arguments (algo, env_id, timesteps, out, seed, progress) and returns its run summary
    (with seed, env_steps, wall_time_s, steps_per_s, best_eval_success_rate, last_eval);
    the learner checks its own arguments first."""
    seeds = check_seeds(seeds)
    timesteps = positive_int("timesteps", timesteps)
    executor = check_executor(executor, workers, address)
    out = Path(out)
    jobs = [dict(algo=algo, env_id=env_id, timesteps=timesteps, out=str(out / f"{SEED_PREFIX}{s}"), seed=s,
                 progress=False, **train_kwargs) for s in seeds]
    start = time.perf_counter()
    runs = run_jobs(train_fn, jobs, executor=executor, workers=workers, address=address, progress=progress,
                    desc=f"{algo} {env_id} seeds")
    summary = {
        "algo": algo,
        "env_id": env_id,
        "seeds": seeds,
        "timesteps_requested": timesteps,
        "executor": executor,
        "workers": workers,
        "wall_time_s": time.perf_counter() - start,
        "runs": [{"seed": r["seed"], "dir": f"{SEED_PREFIX}{r['seed']}", "env_steps": r["env_steps"],
                  "wall_time_s": r["wall_time_s"], "steps_per_s": r["steps_per_s"],
                  "best_eval_success_rate": r["best_eval_success_rate"],
                  "last_eval_success_rate": r["last_eval"]["success_rate"] if r["last_eval"] else None}
                 for r in runs],
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / SWEEP_FILE).write_text(json.dumps(summary, indent=2))
    return summary


def checked_sweep(check_train_args, train_fn, algo: str, env_id: str, timesteps: int, out, seeds,
                  executor: str = "local", workers: int | None = None, address: str | None = None,
                  progress: bool = True, **train_kwargs) -> dict:
    """``run_seeds`` of ``train_fn`` after ``check_train_args`` (algo, env_id, timesteps, n_envs,
    seed, rho, obs_type, overrides) has checked the settings, before any job starts: the sweep
    of the JAX learners (``agents.first_order.sweep``, ``agents.compiled_rl.sweep``)."""
    check_train_args(algo, env_id, timesteps, train_kwargs.get("n_envs"), 0, train_kwargs.get("rho"),
                     train_kwargs.get("obs_type", "state"), train_kwargs.get("overrides"))
    return run_seeds(train_fn, algo, env_id, timesteps, out, seeds, executor, workers, address, progress,
                     **train_kwargs)
