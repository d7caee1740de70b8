"""Several seeds of one compiled setting: ``DIR/seed_<k>/`` runs and ``DIR/sweep.json``,
through ``agents.seed_sweep.checked_sweep`` (the settings checked before any job starts).

    logpush train --algo ppo --backend rejax --env logpush_env/PushT-v0 --timesteps 20000000 \\
        --seeds 0 1 2 --out models/pusht_ppo_rejax
"""
from __future__ import annotations

from functools import partial

from ..seed_sweep import checked_sweep
from .train import check_train_args, train

sweep = partial(checked_sweep, check_train_args, train)
