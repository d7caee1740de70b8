"""Several seeds of one training setting as independent jobs: ``DIR/seed_<k>/`` run
directories (each an ordinary ``logpush train`` output, loadable by ``logpush evaluate``)
and ``DIR/sweep.json`` (the settings and each run's summary).

    logpush train --algo ppo --env logpush_env/PushBox-v0 --timesteps 2000000 \\
        --seeds 0 1 2 3 4 --executor ray --workers 2 --out models/box_ppo_none
"""
from __future__ import annotations

from ..seed_sweep import check_seeds, run_seeds
from .hyperparams import check_algo, hyperparams
from .train import train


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
