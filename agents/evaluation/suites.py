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
tasks in turn, by the seed's remainder mod 3); ``"hard_<kind>/<split>"`` (``hard_obstacle/test``,
``hard_wall/validation``, ...) the split's tasks of one kind: by default those among the
split's default number of seeds (``hard_wall/test``: the wall tasks of ``hard/test``), else the
first ``n_tasks`` of that kind (every third seed).
"""
from __future__ import annotations

from typing import NamedTuple, Optional, Tuple

from logpush_env.hard_tasks import KINDS
from logpush_env.registration import ENV_IDS, HARD_ID

SPLIT_SEEDS = {"test": 1_000_000, "validation": 2_000_000, "demos": 3_000_000}
SPLIT_TASKS = {"test": 100, "validation": 64, "demos": 200}
SPLIT_SPACING = 1_000_000  # at most this many tasks per split, so the splits stay disjoint
PRESET_ENV = {preset: env_id for env_id, preset in ENV_IDS.items()}
HARD_SUITE = "hard"  # suite names "hard/<split>": the hard tasks (``HARD_ID``)
HARD_PRESET = "pusht"  # the preset the hard env draws its tasks on (its registration's)
HARD_KIND_SUITES = {f"{HARD_SUITE}_{kind}": kind for kind in KINDS}  # "hard_<kind>/<split>": one kind's tasks


def preset_of(env_id: str) -> str:
    """The preset name of a LogPush env id, or a ValueError naming the id (the hard env's too:
    its model is not one preset's, see ``base_preset``)."""
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; choose one of {sorted(ENV_IDS)}")
    return ENV_IDS[env_id]


def base_preset(env_id: str) -> str:
    """``preset_of``, but for the hard env (``HARD_ID``) the preset its tasks are drawn on
    (``HARD_PRESET``; each task adds its kind's world, ``hard_tasks.kind_params``)."""
    return HARD_PRESET if env_id == HARD_ID else preset_of(env_id)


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
    env_id = HARD_ID if head == HARD_SUITE or head in HARD_KIND_SUITES else PRESET_ENV.get(head, head)
    if not sep or (env_id not in ENV_IDS and env_id != HARD_ID) or split not in SPLIT_SEEDS:
        raise ValueError(
            f"unknown suite {name!r}; use '<preset>/<split>' with preset in {sorted(PRESET_ENV)} "
            f"or {HARD_SUITE!r} or one of {sorted(HARD_KIND_SUITES)}, and split in {sorted(SPLIT_SEEDS)}"
        )
    start = SPLIT_SEEDS[split]
    if head in HARD_KIND_SUITES:
        first = start + (KINDS.index(HARD_KIND_SUITES[head]) - start) % len(KINDS)  # the kind's first seed
        n = len(range(first, start + SPLIT_TASKS[split], len(KINDS))) if n_tasks is None else int(n_tasks)
        if not 1 <= n <= SPLIT_SPACING // len(KINDS):
            raise ValueError(f"n_tasks must be in [1, {SPLIT_SPACING // len(KINDS)}] for one kind, got {n_tasks!r}")
        return Suite(f"{head}/{split}", env_id, tuple(range(first, first + len(KINDS) * n, len(KINDS))))
    n = SPLIT_TASKS[split] if n_tasks is None else int(n_tasks)
    if not 1 <= n <= SPLIT_SPACING:
        raise ValueError(f"n_tasks must be in [1, {SPLIT_SPACING}] (splits are disjoint), got {n_tasks!r}")
    return Suite(f"{ENV_IDS.get(env_id, HARD_SUITE)}/{split}", env_id, tuple(range(start, start + n)))


def standard_suite(env_id: str, split: str = "test", n_tasks: int | None = None, kind: str | None = None) -> Suite:
    """The standard suite of an env id; the hard env's: its tasks of ``kind`` (all kinds when None)."""
    if env_id == HARD_ID:
        return get_suite(f"{HARD_SUITE}_{kind}/{split}" if kind is not None else f"{HARD_SUITE}/{split}", n_tasks)
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; choose one of {sorted(ENV_IDS)}")
    return get_suite(f"{ENV_IDS[env_id]}/{split}", n_tasks)
