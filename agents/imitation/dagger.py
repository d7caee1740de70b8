"""DAgger (Ross, Gordon, Bagnell, AISTATS 2011) for the BC chunk policy, with the iLQR
planner as the expert: ``logpush dagger --model M --dataset D --rounds K --episodes E``.

Start: a BC model (``agents.imitation.bc``) and the demonstrations it learned from.  Each
round rolls the current policy out on tasks of the ``demos`` split (never the test
split), ``episodes`` tasks in lockstep in the batched env at the data's rho; at each
chunk boundary every episode plays, with probability ``beta`` (Ross et al.'s mixing,
``beta * decay**round``), the expert's chunk instead of the policy's.  Every visited state
is labelled with the expert's chunk from that state, the samples are added to the
aggregate, and the policy is trained further on demonstrations plus aggregate (warm
start from the last round's weights, ``epochs`` epochs; normalization kept).

The expert's label of a state q (``expert_chunks``): a fresh iLQR plan from q, made
exactly as ``planners.ILQRController`` makes its first plan of an episode: from the
heuristic push and from zero controls, the whole rho continuation down to the data's rho,
the cheaper of the two plans; no warm start from earlier states.  The label is the plan's
first ``chunk`` commanded pusher positions (or env actions) along its own rollout, which
is the env's step at the same rho: what the expert, started fresh in state q, would
command for the next ``chunk`` steps.

``out`` receives the final model (``model.pt``, ``run.json`` with one entry per round:
samples, labelling and training time, test success with a bootstrap interval) and the
aggregated samples (``samples.npz``: states (n, 5), label chunks (n, chunk, 2)).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from logpush_env.vector_env import make_batched
from planners.ilqr import ILQROptions, solve
from planners.initial_guess import heuristic_controls
from planners.plan import target_goal

from ..evaluation.runs import RUN_FILE, stored_path
from ..evaluation.suites import get_suite, preset_of
from .bc import (
    BCAgent,
    _check_settings,
    demo_samples,
    evaluate_bc,
    fit,
    label_scale,
    observations,
    save_model,
)
from .datasets import config_of, full_state, targets

SAMPLES_FILE = "samples.npz"
DEFAULTS = dict(rounds=4, episodes=16, max_steps=150, beta=0.0, decay=1.0, noise=0.0, epochs=60, batch=32,
                eval_tasks=100)  # the measured push-T run (docs/imitation.md)


def expert_chunks(params, qs, goal, chunk: int, predict: str = "target", options: ILQROptions | None = None,
                  batch: int = 32, progress: bool = False):
    """The expert's label chunks (n, chunk, 2) of configurations ``qs`` (n, nq) with ``goal``
    (3,), in the model's units (``imitation.label_scale``): fresh iLQR plans (see the module
    docstring), ``batch`` states per call (padded, so one compile serves every call).
    Returns (chunks, planning wall time s)."""
    options = options or ILQROptions()
    if chunk > options.horizon:
        raise ValueError(f"chunk ({chunk}) must be at most the planner's horizon ({options.horizon})")
    qs = np.asarray(qs, np.float64)
    n, horizon, wall = len(qs), options.horizon, 0.0
    out = np.zeros((n, chunk, 2))
    zeros = np.zeros((horizon, 2))
    for i in tqdm(range(0, n, batch), desc="expert labels", unit="call", disable=not progress):
        part = qs[i : i + batch]
        padded = np.concatenate([part, np.repeat(part[-1:], batch - len(part), 0)])
        goals = np.array([target_goal(params, q, goal) for q in padded])
        guesses = np.array([heuristic_controls(params, q, g, horizon) for q, g in zip(padded, goals)])
        result = solve(params, np.concatenate([padded, padded]), np.concatenate([goals, goals]),
                       np.concatenate([guesses, np.repeat(zeros[None], batch, 0)]), options, final_rho=params.rho)
        wall += result.wall_time_s
        best = np.where(result.cost[:batch] <= result.cost[batch:], 0, 1)[: len(part)]
        rows = best * batch + np.arange(len(part))
        actions, states = result.actions[rows, :chunk], result.states[rows, :chunk]
        if predict == "action":
            out[i : i + len(part)] = actions
        else:
            flat = targets(params, states.reshape(-1, params.nq), actions.reshape(-1, 2))
            out[i : i + len(part)] = flat.reshape(len(part), chunk, 2) / label_scale(params, predict)
    return out, wall


def collect(agent: BCAgent, params, preset: str, seeds, goal, beta: float, max_steps: int, rng,
            options: ILQROptions | None = None, batch: int = 32, progress: bool = True, noise: float = 0.0):
    """Roll ``agent`` out on the tasks ``seeds`` (consecutive) in lockstep at ``params.rho``
    for at most ``max_steps`` steps; at every chunk boundary each episode plays the expert's
    chunk with probability ``beta`` (``rng``, a numpy Generator), else the policy's; ``noise``
    (env action units) adds Gaussian noise to every executed action (with ``beta=1``: DART,
    Laskey et al. 2017, the expert's states perturbed, its labels clean).  Returns
    the visited states (n, 5), their expert label chunks (n, chunk, 2), the episodes'
    successes (E,) and the expert's planning time (s)."""
    seeds = list(seeds)
    chunk, predict = agent.policy.chunk, "target" if agent.target is not None else "action"
    env = make_batched(preset, len(seeds), rho=params.rho, max_episode_steps=max_steps)
    env.seed(seeds[0])
    obs, _ = env.reset()
    live, success = np.ones(len(seeds), bool), np.zeros(len(seeds), bool)
    states, labels, planning = [], [], 0.0  # labels: the expert chunk where already known, else None
    with tqdm(total=max_steps, desc="dagger rollout", unit="step", disable=not progress) as bar:
        for t in range(max_steps):
            q = env.layout.unpack_state(np.asarray(env.states))[0]
            if t % agent.execute == 0:
                plan = agent.chunks(obs)
                use_expert = live & (rng.random(len(seeds)) < beta)
                known = {}
                if use_expert.any():
                    expert, wall = expert_chunks(params, q[use_expert], goal, chunk, predict, options, batch)
                    plan[use_expert], planning = expert, planning + wall
                    known = dict(zip(np.flatnonzero(use_expert), expert))
            for i in np.flatnonzero(live):
                states.append(full_state(params, q[i : i + 1])[0])
                labels.append(known.pop(i, None) if t % agent.execute == 0 else None)
            action = agent.to_action(plan[:, t % agent.execute], q[:, :2])
            if noise > 0:
                action = np.clip(action + noise * rng.standard_normal(action.shape), -1.0, 1.0)
            out = env.step(action)
            ended = live & (out["terminated"] | out["truncated"])
            success |= ended & out["is_success"]
            live &= ~ended
            obs = out["obs"]
            bar.update(1)
            if not live.any():
                break
    states = np.array(states)
    missing = [k for k, label in enumerate(labels) if label is None]
    if missing:
        chunks, wall = expert_chunks(params, config_of(params, states[missing]), goal, chunk, predict, options, batch,
                                     progress)
        planning += wall
        for k, c in zip(missing, chunks):
            labels[k] = c
    return states, np.array(labels, np.float32).reshape(-1, chunk, 2), success, planning


def check_dagger(**settings) -> dict:
    """DEFAULTS updated by ``settings``, checked: a ValueError names a bad value."""
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown DAgger setting(s) {sorted(unknown)}; known: {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **settings}
    for name in ("rounds", "episodes", "max_steps", "epochs", "batch", "eval_tasks"):
        least = 0 if name == "eval_tasks" else 1  # no test evaluation with 0
        if isinstance(s[name], bool) or not isinstance(s[name], (int, np.integer)) or s[name] < least:
            raise ValueError(f"{name} must be an integer >= {least}, got {s[name]!r}")
    if not (isinstance(s["beta"], (int, float)) and 0.0 <= s["beta"] <= 1.0):
        raise ValueError(f"beta must be a number in [0, 1], got {s['beta']!r}")
    if not (isinstance(s["noise"], (int, float)) and s["noise"] >= 0.0):
        raise ValueError(f"noise must be a number >= 0 (env action units), got {s['noise']!r}")
    if not (isinstance(s["decay"], (int, float)) and 0.0 < s["decay"] <= 1.0):
        raise ValueError(f"decay must be a number in (0, 1], got {s['decay']!r}")
    return s


def dagger(model, dataset, out, seed: int = 0, progress: bool = True, planner: dict | None = None,
           train: dict | None = None, **settings) -> dict:
    """DAgger from the BC model in ``model`` and its demonstrations ``dataset`` into ``out``
    (see the module docstring).  settings: DEFAULTS (rounds, episodes per round, max_steps
    per episode, beta and its decay per round, epochs per round, batch: states per planner
    call, eval_tasks: of the test suite after each round); ``planner``: ``ILQROptions``
    fields; ``train``: BC settings changed for the rounds (e.g. ``lr``).  Returns run.json."""
    s = check_dagger(**settings)
    base = BCAgent.load(model)
    run = json.loads((Path(model) / RUN_FILE).read_text())
    bc = _check_settings({**run["settings"], **(train or {})})
    options = ILQROptions(**(planner or {}))
    data, path, params, goal, demo_obs, demo_labels, demo_mask = demo_samples(dataset, bc["chunk"], bc["predict"])
    params = params.replace(rho=float(data.attrs["rho"]))
    preset = preset_of(data.attrs["env_id"])
    rng = np.random.default_rng(seed)
    torch.manual_seed(int(seed))
    agent, out = base, Path(out)
    all_states, all_labels = np.zeros((0, 5)), np.zeros((0, bc["chunk"], 2), np.float32)
    history = [{"round": 0, "samples": 0, **_test(model, s["eval_tasks"])}]
    for r in range(1, s["rounds"] + 1):
        start = time.perf_counter()
        seeds = get_suite(f"{preset}/demos", r * s["episodes"]).seeds[(r - 1) * s["episodes"]:]
        beta = s["beta"] * s["decay"] ** (r - 1)
        states, labels, success, planning = collect(agent, params, preset, seeds, goal, beta, s["max_steps"], rng,
                                                    options, s["batch"], progress, s["noise"])
        rollout_wall = time.perf_counter() - start
        all_states, all_labels = np.concatenate([all_states, states]), np.concatenate([all_labels, labels])
        obs = np.concatenate([demo_obs, observations(params, all_states, goal)])
        y = np.concatenate([demo_labels, all_labels])
        m = np.concatenate([demo_mask, np.ones(all_labels.shape[:2], bool)])
        x = torch.from_numpy((obs - agent.mean) / agent.std)
        loss, train_wall = fit(agent.policy, (x,), torch.from_numpy(y), torch.from_numpy(m[..., None]),
                               {**bc, "epochs": s["epochs"]}, seed + r, None, progress, desc=f"dagger round {r}")
        history.append({"round": r, "beta": beta, "tasks": [int(seeds[0]), int(seeds[-1])],
                        "rollout_success": float(success.mean()), "new_samples": int(len(states)),
                        "samples": int(len(all_states)), "labelling_planning_time_s": planning,
                        "rollout_wall_time_s": rollout_wall, "training_time_s": train_wall, "final_loss": loss})
        save_model(out, agent.policy, {})
        np.savez_compressed(out / SAMPLES_FILE, states=all_states, labels=all_labels)
        summary = {**run, "dataset": stored_path(path), "samples": int(len(x)), "final_loss": loss,
                   "settings": {**bc, "hidden": list(bc["hidden"])},
                   "wall_time_s": run["wall_time_s"] + sum(h.get("training_time_s", 0.0) for h in history),
                   "dataset_planning_time_s": run["dataset_planning_time_s"]
                   + sum(h.get("labelling_planning_time_s", 0.0) for h in history),
                   "dagger": {**s, "seed": int(seed), "planner": planner or {}, "train": train or {},
                              "base_model": str(model), "history": history}}
        (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
        history[-1].update(_test(out, s["eval_tasks"]))
        (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
        if progress:
            h = history[-1]
            print(f"round {r}: {h['new_samples']} states labelled in {planning:.0f} s, trained {train_wall:.0f} s, "
                  f"test success {h.get('test_success')} {h.get('test_success_ci95')}")
    return summary


def _test(model_dir, n_tasks: int) -> dict:
    """Test-suite success of the BC model in ``model_dir`` with its 95% bootstrap interval
    (nothing when ``n_tasks`` is 0)."""
    if n_tasks == 0:
        return {}
    result = evaluate_bc(model_dir, n_tasks, progress=False)
    return {"test_success": result["success_rate"], "test_success_ci95": result["success_rate_ci95"],
            "test_final_pos_error_mean_m": result["final_pos_error_mean_m"], "test_wall_time_s": result["wall_time_s"]}


def _run(args) -> dict:
    from ..rl.hyperparams import parse_overrides

    summary = dagger(args.model, args.dataset, args.out, seed=args.seed, progress=not args.no_progress,
                     planner=parse_overrides(args.planner_option), train=parse_overrides(args.hp),
                     rounds=args.rounds, episodes=args.episodes, max_steps=args.max_steps, beta=args.beta,
                     decay=args.decay, noise=args.noise, epochs=args.epochs, batch=args.batch, eval_tasks=args.eval_tasks)
    return {"out": str(args.out), "history": summary["dagger"]["history"]}


def add_subcommands(subparsers) -> None:
    """Add ``dagger`` to an argparse subparsers object."""
    d = DEFAULTS
    cmd = subparsers.add_parser("dagger", help="DAgger: a BC model trained further on planner labels of the states it visits")
    cmd.add_argument("--model", required=True, help="the BC model to start from (a `logpush train --algo bc` output)")
    cmd.add_argument("--dataset", required=True, help="its demonstrations (a `logpush demos` output directory)")
    cmd.add_argument("--out", required=True, help="output directory")
    cmd.add_argument("--rounds", type=int, default=d["rounds"], help=f"rounds ({d['rounds']})")
    cmd.add_argument("--episodes", type=int, default=d["episodes"], help=f"rollouts per round, demos-split tasks ({d['episodes']})")
    cmd.add_argument("--max-steps", type=int, default=d["max_steps"], help=f"steps per rollout ({d['max_steps']})")
    cmd.add_argument("--beta", type=float, default=d["beta"], help="probability of playing the expert's chunk (0)")
    cmd.add_argument("--decay", type=float, default=d["decay"], help="beta's factor per round (1)")
    cmd.add_argument("--noise", type=float, default=d["noise"],
                     help="Gaussian noise on the executed actions, env units (0; with --beta 1: DART)")
    cmd.add_argument("--epochs", type=int, default=d["epochs"], help=f"training epochs per round ({d['epochs']})")
    cmd.add_argument("--batch", type=int, default=d["batch"], help=f"states per planner call ({d['batch']})")
    cmd.add_argument("--eval-tasks", type=int, default=d["eval_tasks"], help="test tasks after each round (100)")
    cmd.add_argument("--seed", type=int, default=0)
    cmd.add_argument("--planner-option", action="append", default=[], metavar="KEY=VALUE",
                     help="an iLQR option of the expert (Python literal), repeatable")
    cmd.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE",
                     help="a BC training setting for the rounds (e.g. lr=3e-4), repeatable")
    cmd.add_argument("--no-progress", action="store_true")
    cmd.set_defaults(func=_run)
