"""Several seeds of one first-order setting: ``DIR/seed_<k>/`` runs and ``DIR/sweep.json``,
through ``agents.seed_sweep.checked_sweep`` (the settings checked before any job starts).

    logpush train --algo shac --env logpush_env/PushBox-v0 --timesteps 2000000 \\
        --seeds 0 1 2 3 4 --out models/box_shac
"""
from __future__ import annotations

from functools import partial

from ..seed_sweep import checked_sweep
from .train import check_train_args, train

sweep = partial(checked_sweep, check_train_args, train)
