"""Several seeds of one training setting as independent jobs: ``DIR/seed_<k>/`` run
directories (each an ordinary ``logpush train`` output, loadable by ``logpush evaluate``)
and ``DIR/sweep.json`` (the settings and each run's summary).

    logpush train --algo ppo --env logpush_env/PushBox-v0 --timesteps 2000000 \\
        --seeds 0 1 2 3 4 --executor ray --workers 2 --out models/box_ppo_none
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..evaluation.runs import SEED_PREFIX, SWEEP_FILE
from ..executor import check_executor, run_jobs
from .hyperparams import check_algo, hyperparams
from .train import _positive_int, train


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


def sweep(algo: str, env_id: str, timesteps: int, out, seeds, executor: str = "local", workers: int | None = None,
          address: str | None = None, progress: bool = True, **train_kwargs) -> dict:
    """Train ``algo`` on ``env_id`` once per seed (``train``'s other arguments in
    ``train_kwargs``), each run a job of ``executor`` (see ``agents.executor.run_jobs``)
    writing ``out/seed_<k>/``.  The arguments are checked before any job starts.
    Returns the sweep summary (also written to ``out/sweep.json``)."""
    seeds = check_seeds(seeds)
    algo = check_algo(algo)
    hyperparams(algo, env_id, train_kwargs.get("overrides"), train_kwargs.get("obs_type", "state"))  # checks them
    return run_seeds(train, algo, env_id, timesteps, out, seeds, executor, workers, address, progress, **train_kwargs)


def run_seeds(train_fn, algo: str, env_id: str, timesteps: int, out, seeds, executor: str = "local",
              workers: int | None = None, address: str | None = None, progress: bool = True, **train_kwargs) -> dict:
    """The sweep of any learner whose module-level ``train_fn`` takes ``train``'s first
    arguments (algo, env_id, timesteps, out, seed, progress) and returns its run summary
    (with seed, env_steps, wall_time_s, steps_per_s, best_eval_success_rate, last_eval);
    the learner checks its own arguments first."""
    seeds = check_seeds(seeds)
    timesteps = _positive_int("timesteps", timesteps)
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
