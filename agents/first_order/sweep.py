"""Several seeds of one first-order setting: ``DIR/seed_<k>/`` runs and ``DIR/sweep.json``,
through ``agents.seed_sweep.run_seeds``.

    logpush train --algo shac --env logpush_env/PushBox-v0 --timesteps 2000000 \\
        --seeds 0 1 2 3 4 --out models/box_shac
"""
from __future__ import annotations

from ..seed_sweep import run_seeds
from .train import check_train_args, train


def sweep(algo: str, env_id: str, timesteps: int, out, seeds, executor: str = "local", workers: int | None = None,
          address: str | None = None, progress: bool = True, **train_kwargs) -> dict:
    """``train`` once per seed (its other arguments in ``train_kwargs``), each a job of
    ``executor``; the arguments are checked before any job starts.  Returns the sweep summary."""
    check_train_args(algo, env_id, timesteps, train_kwargs.get("n_envs"), 0, train_kwargs.get("rho"),
                     train_kwargs.get("obs_type", "state"), train_kwargs.get("overrides"))
    return run_seeds(train, algo, env_id, timesteps, out, seeds, executor, workers, address, progress,
                     **train_kwargs)
