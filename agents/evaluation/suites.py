"""Seeded task suites shared by the RL baseline and the planner.

A suite is an env id and a list of seeds: task ``k`` is the env reset with
``seeds[k]`` (``gymnasium.make(suite.env_id).reset(seed=seeds[k])``), at the
env's rho unless ``suite.rho`` says otherwise.  Standard suites are named
``"<preset>/<split>"`` (``box/test``, ``pusht_norot/validation``, ...): seeds
``SPLIT_SEEDS[split] + k`` for ``k < n_tasks``; the ``demos`` split holds the tasks of
planner demonstrations (imitation data), disjoint from ``test`` and ``validation``.
Training seeds are small integers, far below these.  The hard suite ``"hard/<split>"``
(``HARD_SUITE``) takes the same seeds on ``logpush_env/PushTHard-v0``, whose reset with a
seed is the hard task of that seed (``logpush_env.hard_tasks``: obstacle, wall and slot
tasks in turn, by the seed's remainder mod 3).
"""
from __future__ import annotations

from typing import NamedTuple, Optional, Tuple

from logpush_env.registration import ENV_IDS, HARD_ID

SPLIT_SEEDS = {"test": 1_000_000, "validation": 2_000_000, "demos": 3_000_000}
SPLIT_TASKS = {"test": 100, "validation": 64, "demos": 200}
SPLIT_SPACING = 1_000_000  # at most this many tasks per split, so the splits stay disjoint
PRESET_ENV = {preset: env_id for env_id, preset in ENV_IDS.items()}
HARD_SUITE = "hard"  # suite names "hard/<split>": the hard tasks (``HARD_ID``)


def preset_of(env_id: str) -> str:
    """The preset name of a LogPush env id, or a ValueError naming the id."""
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; choose one of {sorted(ENV_IDS)}")
    return ENV_IDS[env_id]


class Suite(NamedTuple):
    """name, env id, seeds (task k is the env reset with seeds[k]), rho (N m; None: the env's)."""

    name: str
    env_id: str
    seeds: Tuple[int, ...]
    rho: Optional[float] = None


def get_suite(name: str, n_tasks: int | None = None) -> Suite:
    """The standard suite ``"<preset>/<split>"`` (or ``"<env id>/<split>"``), with its
    first ``n_tasks`` tasks (the split's default number by default); ``"hard/<split>"``: the
    hard tasks of the split's seeds."""
    head, sep, split = str(name).rpartition("/")
    env_id = HARD_ID if head == HARD_SUITE else PRESET_ENV.get(head, head)
    if not sep or (env_id not in ENV_IDS and env_id != HARD_ID) or split not in SPLIT_SEEDS:
        raise ValueError(
            f"unknown suite {name!r}; use '<preset>/<split>' with preset in {sorted(PRESET_ENV)} "
            f"or {HARD_SUITE!r}, and split in {sorted(SPLIT_SEEDS)}"
        )
    n = SPLIT_TASKS[split] if n_tasks is None else int(n_tasks)
    if not 1 <= n <= SPLIT_SPACING:
        raise ValueError(f"n_tasks must be in [1, {SPLIT_SPACING}] (splits are disjoint), got {n_tasks!r}")
    start = SPLIT_SEEDS[split]
    return Suite(f"{ENV_IDS.get(env_id, HARD_SUITE)}/{split}", env_id, tuple(range(start, start + n)))


def standard_suite(env_id: str, split: str = "test", n_tasks: int | None = None) -> Suite:
    """The standard suite of an env id."""
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; choose one of {sorted(ENV_IDS)}")
    return get_suite(f"{ENV_IDS[env_id]}/{split}", n_tasks)
