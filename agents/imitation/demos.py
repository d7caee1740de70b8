"""Planner demonstrations: ``logpush demos --preset P --episodes N``.

Episode k is the task of the ``demos`` split (``<preset>/demos``, seeds 3,000,000 + k,
disjoint from the test and validation suites), solved by a planner controller
(``planners.make_controller``: ``ipopt`` (default), the receding-horizon IPOPT MPC, or
``ilqr`` or ``mppi``) and
executed in the standard env at ``rho`` (default 1e-6 N m, near-hard contact) for at
most ``max_steps`` steps.  Jobs (one per episode) go through the shared executor
(in-process, or Ray workers).  ``out`` receives:

- ``demos.zarr``: the successful episodes (``agents.imitation.datasets`` layout);
- ``failed.zarr``: the failed ones, same layout, never mixed in (only when there are any);
- ``demos.json``: counts, success rate, planning and wall times, episodes per minute.

Each finished episode is journaled as it ends (``agents.checkpoints.Journal``, in
``out/journal``); a killed run rerun with the same arguments keeps them and plans the rest.
The zarr files are written under a temporary name and renamed, and the journal removed
after ``demos.json``: no file is ever left half-written.
"""
from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from logpush_env.env import check_rho
from planners import CONTROLLER_NAMES as PLANNERS
from planners import make_controller

from .. import checkpoints
from ..evaluation.runs import stored_path
from ..evaluation.suites import PRESET_ENV, get_suite
from .datasets import EPISODE_FIELDS, ZarrWriter, episode_arrays, full_state

DEFAULT_RHO = 1e-6  # N m: near-hard contact
DEMOS_FILE, FAILED_FILE, SUMMARY_FILE, JOURNAL = "demos.zarr", "failed.zarr", "demos.json", "journal"


def solve_episode(env_id: str, seed: int, rho: float, planner: str, max_steps: int, images: bool,
                  options: dict) -> dict:
    """One demonstration: the env reset with ``seed`` at ``rho`` (N m), driven by the
    planner until success or ``max_steps``.  Returns the step fields (``steps``), the
    episode fields of the dataset, and its wall time (s)."""
    start = time.perf_counter()
    env = gym.make(env_id, rho=rho, max_episode_steps=max_steps)
    controller = make_controller(planner, env, **options)
    obs, info = env.reset(seed=seed)
    controller.reset()
    qs, actions = [env.unwrapped.q], []
    terminated = truncated = False
    while not (terminated or truncated):
        action = np.asarray(controller.act(obs), np.float64)
        obs, _, terminated, truncated, info = env.step(action)
        actions.append(action)
        qs.append(env.unwrapped.q)
    params, qs = env.unwrapped.params, np.array(qs)
    return {
        "steps": episode_arrays(params, qs, np.array(actions), env.unwrapped.goal, images),
        "seed": int(seed),
        "goal": env.unwrapped.goal,
        "final_state": full_state(params, qs[-1:])[0],
        "success": bool(info["is_success"]),
        "planning_time_s": float(controller.planning_time_s),
        "wall_time_s": time.perf_counter() - start,
    }


def make_demos(preset: str, episodes: int, out, planner: str = "ipopt", rho: float = DEFAULT_RHO,
               max_steps: int = 300, images: bool = True, options: dict | None = None, executor: str = "local",
               workers: int | None = None, address: str | None = None, progress: bool = True) -> dict:
    """Make ``episodes`` demonstrations of ``preset`` (the first tasks of its demos split)
    and write them into ``out`` (see the module docstring); returns the summary."""
    from ..executor import check_executor, run_jobs

    if preset not in PRESET_ENV:
        raise ValueError(f"unknown preset {preset!r}; choose one of {sorted(PRESET_ENV)}")
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"max_steps must be an integer >= 1, got {max_steps!r}")
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose one of {list(PLANNERS)}")
    rho = check_rho(rho)
    check_executor(executor, workers, address)
    suite = get_suite(f"{preset}/demos", int(episodes))
    options = dict(options or {})
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    attrs = {"env_id": suite.env_id, "preset": preset, "rho": rho, "planner": planner, "planner_options": options,
             "max_steps": int(max_steps), "split": suite.name, "units": "SI: m, rad; actions in [-1, 1] (x u_max m)"}
    journal = checkpoints.Journal(out / JOURNAL, {**attrs, "images": images})
    done = journal.done()
    todo = [seed for seed in suite.seeds if f"job_{seed}" not in done]
    jobs = [dict(env_id=suite.env_id, seed=seed, rho=rho, planner=planner, max_steps=int(max_steps), images=images,
                 options=options) for seed in todo]
    start = time.perf_counter()
    run_jobs(solve_episode, jobs, executor=executor, workers=workers, address=address, progress=progress,
             desc=f"demos {preset}", on_result=lambda i, result: journal.add(f"job_{todo[i]}", result))
    wall = time.perf_counter() - start
    done = journal.done()
    results = [done[f"job_{seed}"] for seed in suite.seeds]
    files = write_demo_files(out, attrs, results, images)
    successes = sum(r["success"] for r in results)
    summary = {
        **attrs,
        "episodes": len(results),
        "successes": successes,
        "failures": len(results) - successes,
        "success_rate": successes / len(results),
        "failed_seeds": [r["seed"] for r in results if not r["success"]],
        "steps_kept": int(sum(len(r["steps"]["action"]) for r in results if r["success"])),
        "planning_time_s": float(sum(r["planning_time_s"] for r in results)),
        "wall_time_s": wall,
        "episodes_per_minute": 60.0 * len(todo) / wall if todo else None,
        "episodes_from_journal": len(results) - len(todo),  # finished before a kill, kept by this run
        "executor": executor,
        "workers": workers,
        "images": images,
        "files": files,
    }
    checkpoints.write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2))
    journal.close()
    return summary


def write_demo_files(out: Path, attrs: dict, results, images: bool) -> dict:
    """``demos.zarr`` (the successful ``results``) and ``failed.zarr`` (the others, when there
    are any) in ``out``, each written under a temporary name and renamed; their stored names."""
    files = {}
    for name, kept in ((DEMOS_FILE, True), (FAILED_FILE, False)):
        chosen = [r for r in results if r["success"] == kept]
        if not chosen and not kept:
            if (out / name).exists():  # an older run's failures
                shutil.rmtree(out / name)
            continue
        writer = ZarrWriter(out / f"{name}.tmp", {**attrs, "successful": kept}, images)
        for r in chosen:
            writer.append(r["steps"], **{k: r[k] for k in EPISODE_FIELDS})
        writer.close()
        files[name] = stored_path(checkpoints.replace_folder(out / f"{name}.tmp", out / name))
    return files


def _run(args) -> dict:
    from ..rl.hyperparams import parse_overrides

    if args.preset is None:
        raise ValueError("demos need --preset (planner demonstrations) or --expert (a stored teacher agent)")
    return make_demos(args.preset, args.episodes, args.out, planner=args.planner, rho=args.rho or DEFAULT_RHO,
                      max_steps=args.max_steps, images=not args.no_images, options=parse_overrides(args.option),
                      executor=args.executor, workers=args.workers, address=args.address,
                      progress=not args.no_progress)


def add_subcommands(subparsers):
    """Add ``demos`` to an argparse subparsers object; returns its parser (``agents.teaching.teacher``
    adds ``--expert`` to it)."""
    from ..executor import add_executor_arguments

    cmd = subparsers.add_parser("demos", help="planner or teacher demonstrations as a zarr replay buffer (imitation data)")
    cmd.add_argument("--preset", default=None, choices=sorted(PRESET_ENV), help="planner demonstrations of this preset")
    cmd.add_argument("--episodes", type=int, required=True, help="first tasks of the preset's demos split")
    cmd.add_argument("--planner", default="ipopt", choices=PLANNERS, help="planner controller (ipopt: the IPOPT MPC)")
    cmd.add_argument("--rho", type=float, default=None,
                     help=f"execution rho, N m (planners: {DEFAULT_RHO:g}; --expert: the teacher's training rho)")
    cmd.add_argument("--max-steps", type=int, default=300, help="episode cap (300)")
    cmd.add_argument("--out", default="logpush_out/demos", help="output directory")
    cmd.add_argument("--no-images", action="store_true", help="leave out data/img")
    cmd.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                     help="a planner controller option (Python literal), repeatable")
    cmd.add_argument("--no-progress", action="store_true")
    add_executor_arguments(cmd, "the episodes")
    cmd.set_defaults(func=_run)
    return cmd
