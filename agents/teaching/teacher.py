"""Teacher demonstrations: a stored agent labels batched rollouts at vector-env speed.

``logpush demos --expert models/pusht_shac/seed_0 --episodes 1000 --out data/teacher`` (or
``--expert ilqr --preset pusht_gym``: the batched iLQR MPC, ``planners.expert``): episode k
is task k of the teacher's preset's ``demos`` split (seeds 3,000,000 + k), ``batch`` of them at
a time in the batched env at the teacher's rho, every action the teacher's deterministic
``act`` on the batch.  The files are the planner demonstrations' (``agents.imitation.demos``):
``demos.zarr`` (successful episodes, same layout, with frames unless ``images=False``),
``failed.zarr`` and ``demos.json``; ``planning_time_s`` holds each episode's share of the
teacher's labelling time.  Finished batches are journaled as the planner demonstrations'
episodes are: a killed run rerun with the same arguments keeps them.  It sits above the learners (it loads any stored agent), so the
``--expert`` option is added to ``logpush demos`` from here (``add_expert_option``).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from logpush_env import functional as F
from logpush_env.env import check_rho
from logpush_env.params import preset as preset_params
from logpush_env.vector_env import make_batched

from ..evaluation.runs import stored_path
from ..evaluation.suites import get_suite, preset_of
from .. import checkpoints
from ..imitation.datasets import episode_arrays, full_state
from ..imitation.demos import JOURNAL, SUMMARY_FILE, write_demo_files



PLANNER_EXPERTS = ("ilqr", "mppi")  # an --expert that is a planner, not a stored agent


def load_teacher(expert, iterate: str = "chosen", preset: str | None = None, planner_options=None):
    """The teacher named by ``expert``: ``ilqr`` or ``mppi`` (``planners.expert.ILQRExpert``,
    ``MPPIExpert``, on ``preset``, default ``pusht_gym``, with ``planner_options``) or a stored agent's run folder
    (``load_agent(expert, iterate)``) that acts on batches of state observations."""
    from ..models import load_agent

    if str(expert) in PLANNER_EXPERTS:
        from planners.expert import ILQRExpert, MPPIExpert

        kind = ILQRExpert if str(expert) == "ilqr" else MPPIExpert
        return kind(preset or "pusht_gym", **(planner_options or {}))
    if preset is not None or planner_options:
        raise ValueError("a stored --expert takes its own preset, and no --preset or planner options")
    agent = load_agent(expert, iterate)
    if not getattr(agent, "batched", False) or getattr(agent, "obs_type", "state") != "state":
        raise ValueError(f"the teacher in {str(expert)!r} must act on batches of state observations")
    return agent


def teacher_name(expert) -> str:
    """How result files name the teacher: the planner's name, or the run folder's last two parts."""
    return str(expert) if str(expert) in PLANNER_EXPERTS else stored_path(expert)


def teacher_actions(teacher, env) -> np.ndarray:
    """The teacher's actions (N, 2) on the batched ``env``'s current states: a planner expert
    plans from the full states and goals, a stored agent reads the state observations."""
    if hasattr(teacher, "act_on_states"):
        q, _, goal = env.layout.unpack_state(np.asarray(env.states))
        return np.asarray(teacher.act_on_states(q, goal), np.float64)
    return np.asarray(teacher.act(env.state_obs), np.float64).reshape(env.num_envs, 2)


def rollout_batch(agent, preset: str, seeds, rho: float, max_steps: int, success_threshold: float | None = None) -> tuple:
    """The teacher on consecutive ``seeds`` in lockstep, each episode ending at coverage
    ``success_threshold`` (default the env's, 0.95): per episode (configurations (T+1, nq),
    actions (T, 2), goal (3,), success), and the teacher's total act time (s)."""
    threshold = {} if success_threshold is None else {"success_threshold": float(success_threshold)}
    env = make_batched(preset, len(seeds), rho=rho, max_episode_steps=max_steps, **threshold)
    env.seed(int(seeds[0]))
    env.reset()
    agent.reset()
    unpack = env.layout.unpack_state
    q, _, goals = unpack(np.asarray(env.states))
    qs, actions, labelling = [q.copy()], [], 0.0
    length, success = np.zeros(len(seeds), np.int64), np.zeros(len(seeds), bool)
    done = np.zeros(len(seeds), bool)
    while not done.all():
        start = time.perf_counter()
        action = teacher_actions(agent, env)
        labelling += time.perf_counter() - start
        out = env.step(action)
        actions.append(action)
        qs.append(unpack(np.asarray(env.states))[0].copy())
        ended = ~done & (out["terminated"] | out["truncated"])
        length[ended], success[ended] = env.elapsed[ended], out["is_success"][ended]
        done |= ended
    qs, actions = np.stack(qs, 1), np.stack(actions, 1)
    episodes = [(qs[i, : length[i] + 1], actions[i, : length[i]], goals[i].copy(), bool(success[i]))
                for i in range(len(seeds))]
    return episodes, labelling


def teacher_demos(expert, episodes: int, out, rho=None, max_steps: int = 300, images: bool = True,
                  batch: int = 256, progress: bool = True, iterate: str = "chosen", preset: str | None = None,
                  planner_options=None, success_threshold: float | None = None) -> dict:
    """Write ``episodes`` demonstrations of the teacher ``expert`` (``load_teacher``: a run
    folder, its ``best/`` actor unless ``iterate`` is ``last``; or ``ilqr`` on ``preset``) into ``out``;
    with ``success_threshold`` each episode goes on to that coverage (a margin past the
    env's 0.95, so that a learner sees the pushes that finish the task, not a stop at its edge)."""
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
        raise ValueError(f"batch must be an integer >= 1, got {batch!r}")
    if success_threshold is not None:
        F.check_success_threshold(success_threshold)
    agent = load_teacher(expert, iterate, preset, planner_options)
    preset = preset_of(agent.env_id)
    rho = check_rho(agent.rho if rho is None else rho)
    suite = get_suite(f"{preset}/demos", int(episodes))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    params = preset_params(preset, rho=rho)
    attrs = {"env_id": suite.env_id, "preset": preset, "rho": rho, "planner": "teacher", "teacher": teacher_name(expert),
             **({"planner_options": dict(planner_options)} if planner_options else {}),
             **({"success_threshold": float(success_threshold)} if success_threshold is not None else {}),
             "teacher_iterate": agent.iterate, "max_steps": int(max_steps), "split": suite.name, "units": "SI: m, rad; actions in [-1, 1] (x u_max m)"}
    journal = checkpoints.Journal(out / JOURNAL, {**attrs, "images": images, "batch": int(batch)})
    done = journal.done()
    start = time.perf_counter()
    seeds = list(suite.seeds)
    for k in tqdm(range(0, len(seeds), batch), desc=f"teacher {preset}", unit="batch", disable=not progress):
        if f"job_{k}" in done:
            continue
        chunk = seeds[k : k + batch]
        tick = time.perf_counter()
        made, spent = rollout_batch(agent, preset, chunk, rho, max_steps, success_threshold)
        rolled = time.perf_counter() - tick
        journal.add(f"job_{k}", ([episode_record(params, seed, *episode, spent / len(chunk), images)
                                  for seed, episode in zip(chunk, made)], spent, rolled))
    done = journal.done()
    batches = [done[f"job_{k}"] for k in range(0, len(seeds), batch)]
    results = [r for records, _, _ in batches for r in records]
    labelling, rollout_s = sum(b[1] for b in batches), sum(b[2] for b in batches)
    files = write_demo_files(out, attrs, results, images)
    successes = sum(r["success"] for r in results)
    wall = time.perf_counter() - start
    summary = {**attrs, "episodes": len(results), "successes": successes, "failures": len(results) - successes,
               "success_rate": successes / len(results), "failed_seeds": [r["seed"] for r in results if not r["success"]],
               "steps_kept": int(sum(len(r["steps"]["action"]) for r in results if r["success"])),
               "planning_time_s": labelling,
               "rollout_s": rollout_s, "wall_time_s": wall, "episodes_per_s_rollout": len(results) / rollout_s,
               "episodes_per_minute": 60.0 * len(results) / wall, "batch": int(batch), "images": images,
               "files": files}
    checkpoints.write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2))
    journal.close()
    return summary


def episode_record(params, seed, qs, actions, goal, success, labelling_s, images) -> dict:
    """One teacher episode as a planner demonstration's result (``imitation.demos``)."""
    return {"steps": episode_arrays(params, qs, actions, goal, images), "seed": int(seed), "goal": goal,
            "final_state": full_state(params, qs[-1:])[0], "success": bool(success), "planning_time_s": labelling_s}


def add_demos(subparsers) -> None:
    """Add ``demos`` (planner demonstrations, ``agents.imitation.demos``, and with
    ``--expert`` teacher ones) to an argparse subparsers object."""
    from ..imitation.demos import add_subcommands

    add_expert_option(add_subcommands(subparsers))


def add_expert_option(demos) -> None:
    """Give the ``demos`` subparser ``--expert`` and ``--batch``: with ``--expert`` it makes
    teacher demonstrations, else planner ones as before."""
    planner_demos = demos.get_default("func")
    demos.add_argument("--expert", default=None,
                       help="the teacher of batched rollouts: a stored agent (e.g. models/pusht_shac/seed_0) or "
                            "ilqr (the iLQR MPC on --preset, default pusht_gym, with --option cost weights) or mppi "
                            "(state-determined MPPI labels)")
    demos.add_argument("--batch", type=int, default=256, help="--expert: episodes rolled out at once")
    demos.add_argument("--world", default="logpush", choices=["logpush", "gym-pusht"],
                       help="--expert ilqr: where the episodes run; gym-pusht writes Diffusion Policy's push-T zarr "
                            "(gym-pusht's seeds from --first-seed)")
    demos.add_argument("--first-seed", type=int, default=0, help="--world gym-pusht: the first episode's seed")
    demos.add_argument("--success-threshold", type=float, default=None,
                       help="--expert: each episode goes on to this coverage (default the env's, 0.95)")
    from ..evaluation.runs import add_iterate_option

    add_iterate_option(demos, "--expert: the teacher")

    def run(args) -> dict:
        if args.expert is None:
            return planner_demos(args)
        from ..rl.hyperparams import parse_overrides

        if args.world == "gym-pusht":
            from ..imitation.gym_demos import record_in_gym

            if args.expert != "ilqr" or args.preset not in (None, "pusht_gym"):
                raise ValueError("--world gym-pusht records the iLQR MPC planning on pusht_gym: --expert ilqr")
            return record_in_gym(args.episodes, args.out, batch=args.batch, first_seed=args.first_seed,
                                 max_steps=args.max_steps, images=not args.no_images,
                                 planner_options=parse_overrides(args.option), progress=not args.no_progress)
        if args.planner != "ipopt":
            raise ValueError("--expert demonstrations take no --planner (--expert ilqr is the iLQR MPC)")
        if args.success_threshold is not None and args.world != "logpush":
            raise ValueError("--success-threshold goes with --world logpush")
        return teacher_demos(args.expert, args.episodes, args.out, rho=args.rho, max_steps=args.max_steps,
                             images=not args.no_images, batch=args.batch, progress=not args.no_progress,
                             iterate=args.iterate, preset=args.preset, planner_options=parse_overrides(args.option),
                             success_threshold=args.success_threshold)

    demos.set_defaults(func=run)
