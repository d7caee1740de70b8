"""Planner vs RL on the same seeded tasks, in the same env, with the same metrics.

``logpush compare --preset pusht [--quick] [--out DIR]`` runs the planners (IPOPT open loop
and MPC; iLQR MPC and MPPI on the differentiable step, group ``shooting``; the global planner, group ``global``, on request), the RL agents (PPO, SAC; with and without the rho curriculum) and behaviour cloning
of the planner's demonstrations (``bc``; ``dagger``: a stored ``logpush dagger`` model) on the standard test suite of the preset's env,
one single env per episode, and writes:

- ``results.csv``: one row per (method, execution rho, task);
- ``summary.md`` / ``summary.csv``: success rate, mean final coverage, position and angle
  error, steps to success, compute (planner: planning wall time per task; RL: training
  wall time and env steps, plus inference time per step; bc: the demonstrations' planning
  time plus training time, and the demonstration steps), at the env's standard rho;
- ``success_vs_compute.png``, ``final_errors.png``, ``side_by_side.png`` and ``.gif``
  (the first task solved by the planner's MPC and by the best RL agent);
- ``rho_sweep.csv`` / ``rho_sweep.png``: success as the execution rho changes while the
  planner plans, and the agents were trained, at the standard rho;
- ``run.json`` (settings and summary rows) and ``trajectories.npz`` (each method's first
  task), which with ``results.csv`` let ``--append`` add methods to the run later.

Every finished job (a method's tasks at one rho, or ``--tasks-per-job`` of them) is journaled
in ``out/journal`` as it ends (``agents.checkpoints.Journal``): a killed run rerun with the
same arguments keeps them and runs the rest; the files are written under temporary names
and renamed, and the journal removed last.

``--quick`` uses a few tasks and trains tiny RL models (and BC on two demonstrations) on the
spot (labelled ``quick``); the full mode loads the models stored by ``logpush train`` under
``--models`` (``agents.models.stored_models``: ``./models``, else the checkout's), skipping
with one line each a learner whose extra is not installed.  ``--executor ray``
(``--workers``, ``--address``, ``--tasks-per-job``) runs the episodes as jobs on Ray
(``agents.executor``), with the same files.
"""
from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from logpush_env.params import preset as preset_params
from logpush_env.registration import ENV_IDS
from planners.evaluation import planner_controller, run_tasks

from ..evaluation.statistics import (
    format_interval,
    interval_estimates,
    probability_of_improvement,
)
from ..evaluation.stored_files import read_json
from ..evaluation.episodes import EPISODE_KEYS, max_reward, run_episode, world_id
from ..evaluation.suites import standard_suite
from ..checkpoints import Journal, write_text
from ..models import missing_extra, stored_models
from ..teaching.teacher import PLANNER_EXPERTS
from ..executor import add_executor_arguments, check_executor, chunks, run_jobs
from .method_names import GLOBAL_NAMES, METHOD_GROUPS, METHOD_NAMES, PLANNER_NAMES, RL_METHODS, RL_NAMES, SHOOTING_NAMES
from .style import display_name
from ..rl.hyperparams import parse_overrides

PRESET_ENV = {p: env_id for env_id, p in ENV_IDS.items()}
STORED_FOLDERS = {"ppo 10M": "{preset}_ppo_none_10M", "shac": "{preset}_shac",  # under --models
                  "ppo compiled": "{preset}_ppo_rejax", "sac compiled": "{preset}_sac_rejax",  # --backend rejax
                  "diffusion": "diffusion_{preset}", "dagger student": "student_{preset}_state",
                  "dagger student pixels": "student_{preset}_pixels",
                  "dagger student gym pixels": "student_pusht_gymstyle_pixels",  # trained on pusht_gym's frames
                  "diffusion teacher": "diffusion_{preset}_teacher", "diffusion teacher pixels": "diffusion_{preset}_teacher_pixels",
                  "shac 128 copies": "{preset}_shac_128",  # SHAC on twice the env copies
                  "shac 16M": "{preset}_shac_16M",  # SHAC on twice the steps, the same rho schedule
                  "shac 16M, margin": "{preset}_shac_16M_margin",  # the same, training episodes ending at coverage 0.97
                  "shac 16M, margin, randomised": "{preset}_shac_16M_margin_random",  # the same, each copy's model drawn
                  "shac 16M, margin, chosen at 0.97": "{preset}_shac_16M_margin_choice",  # margin, validated at 0.97
                  "shac 16M, margin, chosen on drawn models": "{preset}_shac_16M_margin_robust",  # validated, randomised
                  "shac 16M, tracking, chosen near-hard": "{preset}_shac_16M_track_hard",  # no success end, near-hard choice
                  "shac 16M, tracking, surrogate step": "{preset}_shac_16M_surrogate",  # the same, near-hard rollouts
                  "shac 16M, tracking, chosen near-hard, seeds 5-9": "{preset}_shac_16M_track_hard_5-9",  # five more seeds
                  "shac 16M, margin, chosen near-hard": "{preset}_shac_16M_margin_hard",  # the margin sweep, near-hard choice
                  "shac 16M, margin, chosen near-hard, seeds 5-9": "{preset}_shac_16M_margin_hard_5-9",
                  "student of shac best": "student_{preset}_shacbest_state",  # students of the chosen SHAC actor
                  "student of shac best, randomised": "student_{preset}_shacbest_random_state",
                  "student of shac best, noise": "student_{preset}_shacbest_noise_state",
                  "student of shac selected, randomised": "student_{preset}_shacselected_random_state",  # teacher: gym-pusht 0-99
                  "student of near-hard shac, randomised": "student_{preset}_shacchosen_random_state",  # teacher: the near-hard sweep's, gym-pusht 0-99
                  "pixel student of shac best": "student_{preset}_shacbest_gym_pixels",
                  "pixel student of near-hard shac, randomised": "student_{preset}_shacchosen_random_gym_pixels",
                  "pose reader + selected student": "reader_{preset}_shacselected_gym_pixels",  # frames, read as poses
                  "pose reader + near-hard student": "reader_{preset}_shacchosen_gym_pixels",
                  "keypoint reader + near-hard student": "keypoints_{preset}_shacchosen_gym_pixels",
                  "keypoint reader + selected student": "keypoints_{preset}_shacselected_gym_pixels",  # learned reading
                  "student of ilqr": "student_{preset}_ilqr_state",  # students of the batched iLQR MPC
                  "pixel student of ilqr": "student_{preset}_ilqr_gym_pixels"}
RESULT_KEYS = ("method", "train_seed", "exec_rho") + EPISODE_KEYS  # exec_rho: in gym-pusht, the planners' model rho
TABLE_KEYS = ("method", "success_rate", "success_ci", "runs", "max_reward_mean", "final_coverage_mean", "pos_error_mean_mm",
              "angle_error_mean_deg", "steps_to_success_mean", "planning_s_per_task", "training_s", "training_env_steps",
              "inference_us_per_step", "note")  # summary.md
# summary.csv adds the interval's bounds and the compute over the test episodes (s: planning or inference)
SUMMARY_KEYS = TABLE_KEYS + ("success_low", "success_high", "test_compute_s", "logpush_success")
# logpush_success (in gym-pusht): the same method's success in LogPush, from the --beside summary.csv
CURRICULUM_START = 1e-2  # N m: the RL curriculum's first rho
QUICK = dict(tasks=3, sweep_tasks=3, timesteps=4096, sweep=(1e-3, 1e-5), max_steps=150)
QUICK_DEMOS = 2  # planner demonstrations behind the quick mode's BC
QUICK_EVAL_FREQ = 10**12  # env steps: the quick RL runs evaluate only when training ends
QUICK_N_ENVS = 8  # copies of the env in a quick RL run (the presets' 64-128 make one PPO rollout 8k-16k steps)
FULL = dict(tasks=100, sweep_tasks=20, timesteps=None, sweep=(1e-2, 1e-3, 1e-4, 1e-5, 1e-6), max_steps=300)


@dataclass
class Method:
    """A controller factory (env -> controller with ``reset``/``act``; picklable, e.g. a
    ``functools.partial`` of a module-level function, so that it runs on Ray) and what it
    cost to make."""

    name: str
    make: Callable
    planner: bool
    training_s: Optional[float] = None
    training_env_steps: Optional[int] = None
    note: str = ""
    run: Optional[int] = None  # the training seed of one run of a sweep
    run_dir: Optional[str] = None  # a training run's folder: its validation curve (evaluations.csv)
    obs_type: str = "state"  # the env observation its controller reads
    sampler: bool = False  # a Diffusion Policy: seconds of sampling per episode, as a planner's planning


def select_methods(names) -> tuple:
    """Method names from names and group names (``all``, ``planner``, ``rl``), in table order."""
    chosen = set()
    for name in names:
        if name not in METHOD_GROUPS and name not in METHOD_NAMES:
            raise ValueError(f"unknown method {name!r}; choose from {list(METHOD_GROUPS) + list(METHOD_NAMES)}")
        chosen.update(METHOD_GROUPS.get(name, (name,)))
    return tuple(n for n in METHOD_NAMES if n in chosen)


def rl_methods(preset: str, quick: bool, models: Path, out: Path, timesteps: int, progress: bool, names,
               iterate: str = "chosen"):
    """The RL agents among ``names``: trained on the spot (quick) or loaded from
    ``models/<preset>_<algo>_{none,curriculum}`` (a sweep there: one Method per seed)."""
    from ..evaluation.runs import seed_dirs
    from ..rl.train import train

    env_id = PRESET_ENV[preset]
    methods = []
    for (algo, curriculum), name in zip(RL_METHODS, RL_NAMES):
        if name not in names:
            continue
        folder = (out / "quick_models" if quick else models) / f"{preset}_{algo}_{'curriculum' if curriculum else 'none'}"
        if quick:
            # evaluated once, at the end: with the presets' copies one PPO rollout was longer than a quick
            # budget, and an eval_freq of ``timesteps`` evaluated every few steps inside it
            run = train(algo, env_id, timesteps, folder, n_envs=QUICK_N_ENVS,
                        rho_start=CURRICULUM_START if curriculum else None, n_eval_tasks=2,
                        eval_freq=QUICK_EVAL_FREQ, progress=progress)
            note = f"quick: trained {run['env_steps']} steps on the spot"
        elif seed_dirs(folder):
            for run_dir in seed_dirs(folder):
                run = read_json(run_dir / "run.json")
                methods.append(Method(name, partial(stored_agent, path=str(run_dir.resolve()), iterate=iterate), False,
                                      run["wall_time_s"], run["env_steps"], f"stored sweep {folder.name} (training per seed)",
                                      run["seed"], str(run_dir)))
            continue
        elif (folder / "run.json").is_file():
            run = read_json(folder / "run.json")
            note = f"stored model {folder.name}"
        else:
            print(f"skipping {name}: no trained model in {folder} (train it with `logpush train`)")
            continue
        methods.append(Method(name, partial(stored_agent, path=str(folder.resolve()), iterate=iterate), False, run["wall_time_s"],
                              run["env_steps"], note, run_dir=str(folder)))
    return methods


def imitation_methods(preset: str, quick: bool, models: Path, out: Path, progress: bool, names):
    """Behaviour cloning of the planner (when among ``names``): trained on the spot on
    QUICK_DEMOS planner demonstrations (quick) or loaded from ``models/bc_<preset>``.  Its
    compute is the planning time of the demonstrations plus the training time."""
    from ..imitation.bc import is_bc_model, train_bc

    if "bc" not in names:
        return []
    folder = (out / "quick_models" if quick else models) / f"bc_{preset}"
    if quick:
        from ..imitation.demos import make_demos

        made = make_demos(preset, QUICK_DEMOS, out / "quick_demos", max_steps=QUICK["max_steps"], images=False,
                          progress=progress)
        if not made["successes"]:
            print(f"skipping bc: none of the {QUICK_DEMOS} quick demonstrations succeeded")
            return []
        run = train_bc(out / "quick_demos", folder, epochs=50, progress=progress)
        note = f"quick: {QUICK_DEMOS} demos and training on the spot"
    elif is_bc_model(folder):
        run = read_json(folder / "run.json")
        note = f"stored model {folder.name}"
    else:
        print(f"skipping bc: no trained model in {folder} (make demos with `logpush demos`, then `logpush train --algo bc`)")
        return []
    return [bc_method("bc", folder, run, note, f"{run['episodes']} demos")]


def dagger_methods(preset: str, quick: bool, models: Path, names):
    """DAgger's BC model (when among ``names``; full mode only), loaded from
    ``models/dagger_<preset>`` (``logpush dagger``).  Its compute is the demonstrations' and
    the labels' planning time plus all training (BC and the rounds)."""
    from ..imitation.bc import is_bc_model

    if "dagger" not in names or quick:
        return []
    folder = models / f"dagger_{preset}"
    if not is_bc_model(folder):
        print(f"skipping dagger: no model in {folder} (make one with `logpush dagger`)")
        return []
    run = read_json(folder / "run.json")
    data = f"{run['episodes']} demos + {run['dagger']['history'][-1]['samples']} DAgger states"
    return [bc_method("dagger", folder, run, f"stored model {folder.name}", data)]


def stored_methods(preset: str, quick: bool, models: Path, names, iterate: str = "chosen"):
    """The 10M-step PPO sweep, SHAC and Diffusion Policy (those among ``names``; full mode
    only), loaded from ``models/<preset>_ppo_none_10M``, ``models/<preset>_shac`` (a sweep: one
    Method per seed) and ``models/diffusion_<preset>`` by ``agents.models.load_agent``.
    Compute: the learners' training; diffusion's demonstrations' planning plus its training
    (as BC's)."""
    from ..evaluation.runs import seed_dirs

    methods = []
    for name in (n for n in STORED_FOLDERS if n in names and not quick):
        folder = models / STORED_FOLDERS[name].format(preset=preset)
        runs = seed_dirs(folder) or ([folder] if (folder / "run.json").is_file() else [])
        if not runs:
            algo = "dagger" if "student" in name else name.split()[0]
            backend = " --backend rejax" if name.endswith("compiled") else ""
            print(f"skipping {name}: no trained model in {folder} (train it with `logpush train --algo {algo}{backend}`)")
        needs = missing_extra(runs[0]) if runs else None
        if needs:
            print(f"skipping {name}: {needs}")
            continue
        for run_dir in runs:
            run = read_json(run_dir / "run.json")
            make = partial(stored_agent, path=str(run_dir.resolve()), iterate=iterate)
            obs_type = run.get("obs_type", "state")
            if name.startswith("diffusion"):
                method = bc_method(name, run_dir, run, f"stored model {folder.name}", f"{run['episodes']} demos", make)
                method.sampler = True
            elif run["algo"] == "dagger":  # a student: its rounds plus its teacher's training
                teacher_s = teacher_seconds(models, run)
                method = Method(name, make, False, run["wall_time_s"] + teacher_s, run["samples"],
                                f"stored model {folder.name}; DAgger from {run['teacher']} ({teacher_s:.0f} s "
                                f"training), {run['samples']} labelled states, {run['wall_time_s']:.0f} s")
            elif run["algo"] in ("pose_reader", "keypoint_reader"):  # a reader ahead of a state policy: with its training
                from ..perception.pose_reader import POLICY_DIR

                student = read_json(run_dir / POLICY_DIR / "run.json")
                before = student["wall_time_s"] + teacher_seconds(models, student)
                method = Method(name, make, False, run["wall_time_s"] + before, run["samples"],
                                f"stored model {folder.name}; the block's pose read off the frame by {run['reader']} "
                                f"ahead of {run['state_policy']} ({before:.0f} s of training with its teacher)")
            else:
                method = Method(name, make, False, run["wall_time_s"], run["env_steps"],
                                f"stored {'sweep ' if len(runs) > 1 else ''}{folder.name} (training per seed)",
                                run["seed"] if len(runs) > 1 else None, str(run_dir))
            method.obs_type = obs_type
            methods.append(method)
    return methods


def bc_method(name: str, folder: Path, run: dict, note: str, data: str, make=None) -> Method:
    """The Method of the imitation model in ``folder`` (its ``run.json``: ``run``; ``make``
    its controller factory, the stored agent's by default): compute is the planning that made
    its data plus its training; ``data`` says what it learned from."""
    note += f"; {data}, planning {run['dataset_planning_time_s']:.0f} s + training {run['wall_time_s']:.0f} s"
    compute = run["wall_time_s"] + run["dataset_planning_time_s"]
    make = make or partial(stored_agent, path=str(folder.resolve()))
    return Method(name, make, False, compute, run["samples"], note)


def planner_methods(plan_rho: float, horizon: Optional[int], names, options: Optional[dict] = None,
                    in_world: bool = False):
    """IPOPT open-loop and MPC, iLQR MPC, MPPI and the global planner (those among ``names``),
    planning at ``plan_rho`` (MPPI: sampling on the model at it; the global planner: its
    search's true step and its tracking; None: the env's rho), with the
    option changes ``options`` (e.g. the cost weights ``w_position``) for every planner.
    ``in_world``: the episodes run in another world (gym-pusht), which the global planner may
    not simulate, so it plays one attempt, closed loop."""
    from planners.cost import WEIGHT_NAMES

    unknown = sorted(set(options or {}) - set(WEIGHT_NAMES))
    if unknown:
        raise ValueError(f"unknown planner option(s) {unknown}; the shared ones are the cost weights {list(WEIGHT_NAMES)}")
    steps = dict({"horizon": horizon} if horizon else {}, **(options or {}))
    makers = {
        "planner open-loop": partial(planner_controller, name="ipopt", options=dict(final_rho=plan_rho, **steps),
                                     open_loop=True),
        "planner MPC": partial(planner_controller, name="ipopt", options=dict(final_rho=plan_rho, **steps)),
        "iLQR MPC": partial(planner_controller, name="ilqr", options=dict(final_rho=plan_rho, **steps)),
        "MPPI": partial(planner_controller, name="mppi", options=dict(model_rho=plan_rho, **steps)),
        "global planner": partial(planner_controller, name="global",
                                  options=dict(final_rho=plan_rho, **steps, **({"attempts": 1} if in_world else {}))),
    }
    return [Method(name, makers[name], True) for name in PLANNER_NAMES + SHOOTING_NAMES + GLOBAL_NAMES if name in names]


def stored_agent(env, path: str, iterate: str = "chosen"):
    """``agents.models.load_agent(path, iterate)``: a stored agent as a controller factory
    (``env`` unused)."""
    from ..models import load_agent

    return load_agent(path, iterate)


def teacher_seconds(models: Path, student_run: dict) -> float:
    """The training wall time (s) of a student's teacher (0 for a planner, which has none)."""
    if student_run["teacher"] in PLANNER_EXPERTS:
        return 0.0
    return read_json(models / teacher_folder(student_run) / "run.json")["wall_time_s"]


def teacher_folder(student_run: dict) -> str:
    """The run folder (under the models folder) of a student's teacher: its ``teacher``
    without a trailing ``best`` (the chosen iterate's folder, whose run.json is the run's)."""
    parts = student_run["teacher"].split("/")
    return "/".join(parts[:-1] if parts[-1] == "best" else parts)


def summarize(method: Method, rows, inference_steps: int) -> dict:
    success = [r["success"] for r in rows]
    to_success = [r["steps_to_success"] for r in rows if r["success"]]
    compute = sum(r["compute_s"] for r in rows)
    return {
        "method": method.name,
        "success_rate": float(np.mean(success)),
        "max_reward_mean": float(np.mean([max_reward(r["max_coverage"]) for r in rows])),
        "final_coverage_mean": float(np.mean([r["final_coverage"] for r in rows])),
        "pos_error_mean_mm": 1e3 * float(np.mean([r["final_pos_error_m"] for r in rows])),
        "angle_error_mean_deg": float(np.degrees(np.mean([r["final_angle_error_rad"] for r in rows]))),
        "steps_to_success_mean": float(np.mean(to_success)) if to_success else None,
        "planning_s_per_task": compute / len(rows) if method.planner else None,
        "training_s": method.training_s,
        "training_env_steps": method.training_env_steps,
        "inference_us_per_step": None if method.planner else 1e6 * compute / max(inference_steps, 1),
        "note": method.note,
        "test_compute_s": compute,
    }


def run_success(results, name: str, rho: float) -> dict:
    """Training seed (None for a single model or a planner) -> success rate of ``name`` on the tasks at ``rho``."""
    runs = {}
    for r in results:
        if r["method"] == name and r["exec_rho"] == rho:
            runs.setdefault(r.get("train_seed"), []).append(float(r["success"]))
    return {seed: float(np.mean(v)) for seed, v in runs.items()}


def pool_runs(rows, results, base_rho: float) -> list:
    """One summary row per method: a sweep's runs pooled, its success rate their IQM with a
    95% stratified bootstrap interval over training seeds (``success_ci``); a single model's
    or a planner's success rate (the mean over tasks) with a bootstrap interval over tasks
    (``runs`` None).  Other columns: means over the runs."""
    pooled = []
    for name in dict.fromkeys(r["method"] for r in rows):
        group = [r for r in rows if r["method"] == name]
        row = dict(group[0])
        for key in row:
            values = [g[key] for g in group if isinstance(g[key], float)]
            if values:  # runs without a value (no success: no steps to success) left out
                row[key] = float(np.mean(values))
        runs = run_success(results, name, base_rho)
        if len(runs) > 1:
            est = interval_estimates({name: [[v] for v in runs.values()]})[name]
            point, ci = est["iqm"], est["iqm_ci"]
            row.update(success_rate=point, runs=len(runs))
        else:
            tasks = [[float(r["success"])] for r in results if r["method"] == name and r["exec_rho"] == base_rho]
            est = interval_estimates({name: tasks})[name]
            point, ci = est["mean"], est["mean_ci"]
            row.update(runs=None)
        row.update(success_ci=format_interval(point, ci), success_low=ci[0], success_high=ci[1])
        pooled.append(row)
    return pooled


def curriculum_improvement(results, base_rho: float) -> dict:
    """``"<algo>+curriculum vs <algo>"`` -> probability of improvement over training seeds,
    for the algorithms with a sweep of both."""
    out = {}
    for algo in dict.fromkeys(a for a, _ in RL_METHODS):
        with_cur, without = run_success(results, f"{algo}+curriculum", base_rho), run_success(results, algo, base_rho)
        if len(with_cur) > 1 and len(without) > 1:
            out[f"{algo}+curriculum vs {algo}"] = probability_of_improvement(list(with_cur.values()),
                                                                             list(without.values()))
    return out


def write_csv(path: Path, rows, keys) -> Path:
    """The rows as a CSV file of columns ``keys``, written atomically."""
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=keys)
    writer.writeheader()
    writer.writerows(rows)
    return write_text(path, text.getvalue())


def markdown_table(rows, keys) -> str:
    def fmt(v):
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.3g}"
        return str(v)

    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(display_name(r[k]) if k == "method" else fmt(r.get(k)) for k in keys) + " |"
              for r in rows]
    return "\n".join(lines) + "\n"


RESULT_TYPES = dict(train_seed=int, exec_rho=float, seed=int, success=lambda cell: cell == "True",
                    steps_to_success=int, steps=int, final_coverage=float, final_pos_error_m=float,
                    final_angle_error_rad=float, max_coverage=float, compute_s=float)  # results.csv's cells (empty: None)


def read_results(path: Path) -> list:
    """The rows of a ``results.csv`` that ``compare`` wrote, with their types back."""
    with Path(path).open(newline="") as f:
        return [{key: None if cell == "" else RESULT_TYPES.get(key, str)(cell) for key, cell in row.items()}
                for row in csv.DictReader(f)]


FAILED_KEY = "failed"  # trajectories.npz's key of a failed episode: "failed <k> <seed> <method>"
FAILED_KEPT = 3  # failed episodes kept per method (failures.png draws them)


def failed_arrays(failed: dict) -> dict:
    """The first ``FAILED_KEPT`` failed episodes of each method (method -> [(seed, states)]) as
    trajectories.npz entries."""
    return {f"{FAILED_KEY} {k} {seed} {name}": states for name, episodes in failed.items()
            for k, (seed, states) in enumerate(episodes[:FAILED_KEPT])}


def previous_run(out: Path, keep) -> tuple:
    """Results, summary rows, first-task trajectories, training curves and failed episodes
    (method -> [(seed, states)]) of the methods in ``keep`` from an earlier run written to
    ``out`` (its run.json, results.csv and trajectories.npz; nothing when there is none)."""
    if not (out / "run.json").is_file():
        return [], [], {}, {}, {}
    run = read_json(out / "run.json")
    failed = {}
    with np.load(out / "trajectories.npz") as stored:
        trajectories = {name: stored[name] for name in stored.files if name in keep}
        for key in sorted(stored.files):  # "failed 0 ...", "failed 1 ...": in the order they were kept
            if key.startswith(f"{FAILED_KEY} "):
                _, _, seed, name = key.split(" ", 3)
                if name in keep:
                    failed.setdefault(name, []).append((int(seed), stored[key]))
    results = [r for r in read_results(out / "results.csv") if r["method"] in keep]
    curves = {name: curve for name, curve in run.get("curves", {}).items() if name in keep}
    return results, [r for r in run["summary"] if r["method"] in keep], trajectories, curves, failed


def training_curves(methods) -> dict:
    """Method name -> (training wall time s, validation success) during training, the means
    over its runs' evaluations, for the methods with training runs."""
    from ..evaluation.curves import SUCCESS, mean_curve, read_runs

    run_dirs = {}
    for method in methods:
        if method.run_dir is not None:
            run_dirs.setdefault(method.name, []).append(method.run_dir)
    return {name: mean_curve([run for group in read_runs(dirs) for run in group], SUCCESS, "wall_time_s")
            for name, dirs in run_dirs.items()}


def compare(preset: str = "pusht", quick: bool = False, out="logpush_out/compare", models=None,
            tasks: Optional[int] = None, timesteps: Optional[int] = None, sweep=None, max_steps: Optional[int] = None,
            horizon: Optional[int] = None, methods=("all",), append: bool = False, progress: bool = True,
            executor: str = "local", workers: Optional[int] = None, address: Optional[str] = None,
            tasks_per_job: Optional[int] = None, sweep_tasks: Optional[int] = None, world: str = "logpush",
            beside=None, planner_options: Optional[dict] = None, iterate: str = "chosen", first_seed: int = 0) -> dict:
    """Run the comparison and write its files into ``out``; returns the summary rows and paths.

    ``methods``: method and group names (see ``select_methods``).  ``append``: keep the
    other methods' results of an earlier run in ``out`` (same preset, tasks and sweep),
    e.g. to re-run the RL agents after retraining without planning again.  The episodes run
    as jobs of ``executor`` (``agents.executor.run_jobs``; ``workers``, ``address`` as there):
    one per (method, execution rho), or per ``tasks_per_job`` tasks of it; the files are the
    same whichever executor and chunking (but for wall times).  The table is on ``tasks``
    test tasks at the preset's rho, the rho sweep on the first ``sweep_tasks`` of them (full
    mode: 100 and 20).  Quick mode trains its models in this process first.  ``planner_options``:
    cost-weight changes for every planner (``planner_methods``).  ``iterate``: the stored
    learners act with the ``best/`` actor chosen on their validation suite (``chosen``), or with
    their last (``last``).

    ``world="gym-pusht"`` runs every episode in gym-pusht through the bridge (episodes:
    gym-pusht's seeds ``first_seed``, ``first_seed`` + 1, ...), the planners planning on ``preset``'s model (``pusht``, or
    ``pusht_gym``, the model calibrated to gym-pusht) and the learners loaded as for that
    preset; the rho sweep is then the planners' model rho (the learners run once), and each
    summary row gets ``logpush_success``, the method's success in the LogPush comparison
    whose ``summary.csv`` is ``beside`` (default ``docs/compare/<preset>/summary.csv``)."""
    if preset not in PRESET_ENV:
        raise ValueError(f"unknown preset {preset!r}; choose one of {sorted(PRESET_ENV)}")
    in_world = world != "logpush"
    if in_world:
        world_id(world)  # checks the name
        if not preset_params(preset).rotation:
            raise ValueError(f"world {world!r} is push-T with rotation: the preset must be 'pusht' or 'pusht_gym', "
                             f"got {preset!r}")
    mode = QUICK if quick else FULL
    tasks = int(mode["tasks"] if tasks is None else tasks)
    sweep_tasks = min(tasks, int(mode["sweep_tasks"] if sweep_tasks is None else sweep_tasks))
    sweep = tuple(mode["sweep"] if sweep is None else sweep)
    max_steps = int(mode["max_steps"] if max_steps is None else max_steps)
    for name, value in (("tasks", tasks), ("sweep_tasks", sweep_tasks), ("max_steps", max_steps)):
        if value < 1:
            raise ValueError(f"{name} must be >= 1, got {value!r}")
    if any(not float(r) > 0 for r in sweep):
        raise ValueError(f"rho sweep values must be > 0, got {sweep!r}")
    names = select_methods(methods)
    executor = check_executor(executor, workers, address)
    chunks(range(tasks), tasks_per_job)  # checks tasks_per_job
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    env_id = world_id(world) if in_world else PRESET_ENV[preset]
    base_rho = float(preset_params(preset).rho)
    if in_world and (isinstance(first_seed, bool) or not isinstance(first_seed, int) or first_seed < 0):
        raise ValueError(f"first_seed must be an integer >= 0 (gym-pusht's seeds), got {first_seed!r}")
    seeds = list(range(first_seed, first_seed + tasks)) if in_world else standard_suite(env_id, "test", tasks).seeds
    rhos = (base_rho,) + tuple(r for r in sweep if not np.isclose(r, base_rho))
    settings = {"preset": preset, "quick": quick, "tasks": tasks, "sweep_tasks": sweep_tasks, "rhos": list(rhos),
                "max_steps": max_steps, **({"world": world} if in_world else {}),
                **({"iterate": iterate} if iterate != "chosen" else {}),
                **({"first_seed": first_seed} if in_world and first_seed else {}),
                **({"planner_options": planner_options} if planner_options else {})}
    kept = tuple(n for n in METHOD_NAMES if n not in names) if append else ()
    if append and not (out / "run.json").is_file():
        raise ValueError(f"append: no earlier run to keep in {str(out)!r} (its run.json, results.csv and "
                         f"trajectories.npz are missing), so the other methods' results would be lost; run without --append")
    results, summary, trajectories, curves, failed = previous_run(out, kept)
    if results and read_json(out / "run.json")["settings"] != settings:
        raise ValueError(f"append: the earlier run in {str(out)!r} has other settings than {settings}")
    models = None if quick else stored_models(models)
    methods = planner_methods(None if in_world else base_rho, horizon, names, planner_options, in_world) + rl_methods(
        preset, quick, models, out, int(timesteps or mode["timesteps"] or 0), progress, names, iterate
    ) + imitation_methods(preset, quick, models, out, progress, names) + dagger_methods(
        preset, quick, models, names) + stored_methods(preset, quick, models, names, iterate)
    cells = [(method, rho) for method in methods for rho in (rhos if method.planner or not in_world else rhos[:1])]
    jobs, owners = [], []
    for k, (method, rho) in enumerate(cells):
        for chunk in chunks(seeds if rho == base_rho else seeds[:sweep_tasks], tasks_per_job):
            jobs.append(dict(env_id=env_id, make_controller=method.make, seeds=chunk,
                             episode=partial(run_episode, max_steps=max_steps),
                             env_kwargs={"rho": rho, **({"model": preset} if in_world else {}),
                                         **({"obs_type": method.obs_type} if method.obs_type != "state" else {})}))
            owners.append(k)
    journal = Journal(out / "journal", {**settings, "cells": [(m.name, m.run, float(r)) for m, r in cells],
                                         "seeds": [int(x) for x in seeds], "tasks_per_job": tasks_per_job})
    finished = journal.done()
    todo = [i for i in range(len(jobs)) if f"job_{i}" not in finished]
    if executor != "local":  # side by side, the long jobs (planners, samplers) first: the workers end together
        long = [method.planner or method.sampler for method, _ in cells]
        todo.sort(key=lambda i: not long[owners[i]])
    run_jobs(run_tasks, [jobs[i] for i in todo], executor=executor, workers=workers, address=address,
             progress=progress, desc=f"compare {preset}", on_result=lambda i, result: journal.add(f"job_{todo[i]}", result))
    finished = journal.done()
    done = [finished[f"job_{i}"] for i in range(len(jobs))]
    computed = []
    for k, (method, rho) in enumerate(cells):
        episodes = [episode for owner, chunk in zip(owners, done) if owner == k for episode in chunk]
        rows = [row for row, _ in episodes]
        results += [{"method": method.name, "train_seed": method.run, "exec_rho": rho, **r} for r in rows]
        if rho == base_rho:
            trajectories.setdefault(method.name, episodes[0][1])  # the first task's (a sweep: its first seed's, as the title)
            failed.setdefault(method.name, []).extend((row["seed"], states) for row, states in episodes
                                                      if not row["success"])
            computed.append(summarize(method, rows, sum(r["steps"] for r in rows)))
    summary += pool_runs(computed, results, base_rho)
    if in_world:
        add_beside(summary, beside if beside is not None else Path(models or ".").resolve().parent / "docs" / "compare"
                   / preset / "summary.csv")
    order = {name: i for i, name in enumerate(METHOD_NAMES)}
    summary.sort(key=lambda row: order[row["method"]])
    results.sort(key=lambda row: order[row["method"]])
    done = [row["method"] for row in summary]
    curves.update(training_curves(methods))
    # run.json, results.csv and trajectories.npz together are what --append reads back
    write_text(out / "run.json", json.dumps({"settings": settings, "summary": summary, "curves": curves}))
    np.savez(out / "trajectories.tmp.npz", **trajectories, **failed_arrays(failed))
    os.replace(out / "trajectories.tmp.npz", out / "trajectories.npz")
    files = {
        "results": write_csv(out / "results.csv", results, RESULT_KEYS),
        "summary_csv": write_csv(out / "summary.csv", summary, SUMMARY_KEYS),
    }
    write_text(out / "summary.md", summary_markdown(settings, summary, results, seeds))
    files["summary_md"] = out / "summary.md"
    sweep_rows = [  # the sweep's tasks at every rho, the base rho included
        {"method": name, "exec_rho": rho,
         "success_rate": float(np.mean([r["success"] for r in results if r["method"] == name and r["exec_rho"] == rho
                                        and r["seed"] in seeds[:sweep_tasks]]))}
        for name in done for rho in rhos
        if any(r["method"] == name and r["exec_rho"] == rho for r in results)
    ]
    files["rho_sweep_csv"] = write_csv(out / "rho_sweep.csv", sweep_rows, ("method", "exec_rho", "success_rate"))
    from .plots import failures, plot_all

    files.update(plot_all(out, preset, summary, results, sweep_rows, trajectories, base_rho, curves, world))
    files.update(failures(out, preset_params(preset), results, base_rho, failed))
    journal.close()
    return {"preset": preset, "quick": quick, "tasks": tasks, "summary": summary,
            "probability_of_improvement": curriculum_improvement(results, base_rho), "files": {k: str(v) for k, v in files.items()}}


def summary_markdown(settings: dict, summary, results, seeds) -> str:
    """summary.md: the title (preset, tasks or gym-pusht episodes, rho), the table (in
    gym-pusht with LeRobot's names for its metrics) and the curriculum's probabilities of
    improvement."""
    preset, tasks, base_rho, in_world = settings["preset"], settings["tasks"], settings["rhos"][0], "world" in settings
    title = (f"{preset}: {tasks} gym-pusht episodes (seeds {seeds[0]}-{seeds[-1]}), planners planning at rho = "
             f"{base_rho:g} N m"
             if in_world else f"{preset}: {tasks} tasks of the test suite, executed at rho = {base_rho:g} N m")
    title += " (quick)" if settings["quick"] else ""
    improvement = curriculum_improvement(results, base_rho)
    keys = TABLE_KEYS + (("logpush_success",) if in_world else ())
    if in_world:  # LeRobot's names for gym-pusht's two metrics
        for row in summary:
            row["pc_success"], row["avg_max_reward"] = 100.0 * row["success_rate"], row["max_reward_mean"]
        keys = ("method", "pc_success", "avg_max_reward") + tuple(k for k in keys if k not in (
            "method", "success_rate", "max_reward_mean"))
    return f"# {title}\n\n" + markdown_table(summary, keys) + "".join(
        f"\nProbability of improvement, {pair}: {format_interval(p['probability'], p['ci'])}\n"
        for pair, p in improvement.items())


def redraw(out) -> dict:
    """Draw the figures and write summary.md of the comparison stored in ``out`` again from its
    files (run.json, results.csv, rho_sweep.csv, trajectories.npz), in the current style and
    names; returns their paths."""
    from .plots import failures, plot_all

    out = Path(out)
    if not (out / "run.json").is_file():
        raise ValueError(f"redraw: {str(out)!r} holds no comparison (no run.json)")
    settings = read_json(out / "run.json")["settings"]
    results, summary, trajectories, curves, failed = previous_run(out, METHOD_NAMES)
    with (out / "rho_sweep.csv").open(newline="") as f:
        sweep_rows = [dict(method=r["method"], exec_rho=float(r["exec_rho"]), success_rate=float(r["success_rate"]))
                      for r in csv.DictReader(f)]
    files = plot_all(out, settings["preset"], summary, results, sweep_rows, trajectories, settings["rhos"][0], curves,
                     settings.get("world", "logpush"))
    files.update(failures(out, preset_params(settings["preset"]), results, settings["rhos"][0], failed))
    first = settings.get("first_seed", 0)
    seeds = list(range(first, first + settings["tasks"])) if "world" in settings else [None]
    files["summary_md"] = write_text(out / "summary.md", summary_markdown(settings, summary, results, seeds))
    return {"out": str(out), "files": {k: str(v) for k, v in files.items()}}


def add_beside(summary, path) -> None:
    """Each summary row's ``logpush_success``: its method's ``success_rate`` in the LogPush
    comparison's ``summary.csv`` at ``path`` (None where the file or the method is missing)."""
    path = Path(path)
    stored = {}
    if path.is_file():
        with path.open(newline="") as f:
            stored = {row["method"]: float(row["success_rate"]) for row in csv.DictReader(f)}
    for row in summary:
        row["logpush_success"] = stored.get(row["method"])


def _run(args) -> dict:
    if args.redraw:
        return redraw(args.out)
    return compare(args.preset, args.quick, args.out, args.models, args.tasks, args.timesteps, args.sweep,
                   args.max_steps, args.horizon, args.methods, args.append, progress=not args.no_progress,
                   executor=args.executor, workers=args.workers, address=args.address, tasks_per_job=args.tasks_per_job,
                   sweep_tasks=args.sweep_tasks, world=args.world, beside=args.beside,
                   planner_options=parse_overrides(args.planner_option), iterate=args.iterate,
                   first_seed=args.first_seed)


def add_subcommands(subparsers) -> None:
    """Add ``compare`` to an argparse subparsers object."""
    from ..evaluation.runs import add_iterate_option

    cmd = subparsers.add_parser("compare", help="planner vs RL on the same seeded tasks: table, plots, rho sweep")
    cmd.add_argument("--preset", choices=sorted(PRESET_ENV), default="pusht")
    cmd.add_argument("--quick", action="store_true", help="few tasks, tiny RL models trained on the spot")
    cmd.add_argument("--out", default="logpush_out/compare")
    cmd.add_argument("--models", default=None, help="stored `logpush train` outputs (full mode; default ./models, "
                                                    "else the checkout's models/)")
    cmd.add_argument("--tasks", type=int, default=None, help=f"tasks of the test suite (quick {QUICK['tasks']}, full {FULL['tasks']})")
    cmd.add_argument("--timesteps", type=int, default=None, help=f"quick mode's RL budget per agent ({QUICK['timesteps']})")
    cmd.add_argument("--sweep", type=float, nargs="+", default=None, help="execution rhos of the sweep, N m")
    cmd.add_argument("--sweep-tasks", type=int, default=None,
                     help=f"first tasks the rho sweep runs (quick: all, full {FULL['sweep_tasks']})")
    cmd.add_argument("--max-steps", type=int, default=None, help="episode cap (quick 150, full 300)")
    cmd.add_argument("--horizon", type=int, default=None, help="planner horizon (the planner's default)")
    cmd.add_argument("--methods", nargs="+", default=["all"], help=f"methods or groups: {list(METHOD_GROUPS)} or names")
    cmd.add_argument("--append", action="store_true", help="keep the other methods' results of an earlier run in --out")
    cmd.add_argument("--world", default="logpush", choices=["logpush", "gym-pusht"],
                     help="where the episodes run: LogPush's env, or gym-pusht (pymunk) through the bridge")
    cmd.add_argument("--first-seed", type=int, default=0, help="--world gym-pusht: the first episode's seed (0)")
    cmd.add_argument("--beside", default=None,
                     help="--world gym-pusht: the LogPush comparison's summary.csv beside it (docs/compare/pusht)")
    cmd.add_argument("--planner-option", action="append", default=[], metavar="KEY=VALUE",
                     help="a cost weight for every planner (e.g. w_position=30), repeatable")
    add_iterate_option(cmd, "every stored learner")
    cmd.add_argument("--redraw", action="store_true", help="only draw the figures of the comparison in --out again")
    cmd.add_argument("--no-progress", action="store_true")
    add_executor_arguments(cmd, "the episodes (one job per method and rho, or per --tasks-per-job tasks)",
                           tasks_per_job=True)
    cmd.set_defaults(func=_run)
