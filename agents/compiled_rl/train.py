"""Training of rejax's PPO or SAC compiled with a LogPush env (``logpush_env.gymnax_env``):
the learner's iterations and the env's steps are one XLA program, no Python per step.

``train(...)`` writes into ``out`` the layout of every learner of the project: ``actor.msgpack``
and ``normalizer.npz`` (the final actor, ``agent``), ``run.json`` (settings,
hyperparameters, versions, wall time, env steps, throughput, last evaluation),
``evaluations.csv`` (the learning curve on the validation suite), ``best/`` (the actor chosen
on that suite, ``choice.json`` says by what rule and model) and ``progress.csv`` (one line per
compiled chunk: env steps, train rho, wall and training seconds).

The iterations run in chunks (one compiled call each) of ``eval_freq`` env steps, or of
``checkpoint_freq`` when given; ``checkpoint.pkl`` (``agents.checkpoints``) is written after
each chunk that ends with an evaluation or a checkpoint: rejax's whole training state (the
networks, optimisers, normalisers, replay buffer, env copies, PRNG key), the evaluation
history and the best score.  The same ``train`` rerun on the same ``out`` resumes from it and
ends, on CPU, with the same actor to the bit as a run never stopped.
"""
from __future__ import annotations

import csv
import json
import math
import platform
import shutil
import time
from pathlib import Path

import flax
import jax
import numpy as np
import rejax
from tqdm import tqdm

from logpush_env import functional as F
from logpush_env.registration import HARD_ID, MAX_EPISODE_STEPS

from .. import checkpoints
from ..evaluation.evaluate import run_suite, summarize
from ..evaluation.runs import BEST_DIR, EVAL_FILE, EVAL_KEYS, RUN_FILE, write_choice
from ..evaluation.suites import PRESET_ENV, base_preset, standard_suite
from ..rho_curriculum import RhoCurriculum
from ..seed_sweep import positive_int
from ..train_args import check_run, checked_randomise, target_rho
from .agent import CompiledAgent, init_state, make_algo, make_env, save_model
from .hyperparams import BACKEND, check_algo, hyperparams

PROGRESS_FILE = "progress.csv"
PROGRESS_KEYS = ("chunk", "env_steps", "train_rho", "wall_time_s", "train_time_s")


def steps_per_iteration(algo: str, hp: dict) -> int:
    """Env steps of one rejax iteration: n_envs x num_steps (PPO), n_envs (SAC)."""
    return hp["n_envs"] * (hp["num_steps"] if algo == "ppo" else 1)


def check_train_args(algo, env_id, timesteps, n_envs, seed, rho, obs_type, overrides):
    """Checked (algo, timesteps, hyperparameters, target rho); a ValueError names a bad value."""
    algo = check_algo(algo)
    base_id = PRESET_ENV[base_preset(env_id)] if env_id == HARD_ID else env_id  # the hard env: its preset's checks
    preset, timesteps, overrides = check_run(base_id, timesteps, n_envs, seed, obs_type, overrides,
                                             "the compiled learners")
    hp = hyperparams(algo, env_id, overrides)
    hp["randomise"] = checked_randomise(preset, "randomise", hp["randomise"])
    rho = target_rho(preset, rho)
    return algo, timesteps, hp, rho


@jax.jit
def _run_chunk(algo, ts, n):
    """``n`` rejax iterations of ``algo`` from ``ts`` (``n`` traced: one compile for every chunk
    length; ``algo``'s numbers, the model's rho among them, are traced too)."""
    return jax.lax.fori_loop(0, n, lambda _, t: algo.train_iteration(t), ts)


def train(algo: str, env_id: str, timesteps: int, out, n_envs: int | None = None, seed: int = 0, rho=None,
          rho_start=None, curriculum_fraction: float = 0.5, overrides: dict | None = None,
          eval_freq: int | None = None, n_eval_tasks: int | None = None, progress: bool = True,
          obs_type: str = "state", checkpoint_freq: int | None = None) -> dict:
    """Train ``algo`` ("ppo" or "sac") on ``env_id`` for at least ``timesteps`` env steps (whole
    iterations) at ``rho`` (N m; the preset's by default), or from ``rho_start`` down to ``rho``
    over the first ``curriculum_fraction`` of training (geometric, ``agents.rho_curriculum``).
    Evaluation every ``eval_freq`` env steps (default timesteps / 20) and at the end, on the
    validation suite (module docstring).  Returns the run summary (run.json)."""
    algo_name, timesteps, hp, rho = check_train_args(algo, env_id, timesteps, n_envs, seed, rho, obs_type,
                                                     overrides)
    seed = int(seed)
    if rho_start is None and hp["rho_start"] is not None and hp["rho_start"] > rho:
        rho_start = hp["rho_start"]
    rho_at = (lambda progress: rho) if rho_start is None else RhoCurriculum(rho_start, rho, curriculum_fraction)
    eval_freq = positive_int("eval_freq", eval_freq) if eval_freq is not None else max(timesteps // 20, 1)
    checkpoint_freq = positive_int("checkpoint_freq", checkpoint_freq) if checkpoint_freq is not None else None
    suite = standard_suite(env_id, "validation", n_eval_tasks, hp.get("kind"))  # hard: the kind's tasks
    validation_rho = rho if hp["validation_rho"] is None else hp["validation_rho"]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    env = make_env(env_id, hp, rho)
    algo = make_algo(algo_name, env, hp)
    per_iteration = steps_per_iteration(algo_name, hp)
    iterations = math.ceil(timesteps / per_iteration)
    chunk = math.ceil(min(eval_freq, checkpoint_freq or eval_freq) / per_iteration)
    ts = init_state(algo, seed, hp.get("log_std_init"))
    record = {"algo": algo_name, "backend": BACKEND, "env_id": env_id, "timesteps": timesteps, "seed": seed,
              "rho": rho, "curriculum": rho_at.as_dict() if rho_start is not None else None, "hyperparams": hp,
              "eval_freq": eval_freq, "checkpoint_freq": checkpoint_freq, "eval_suite": suite.name,
              "eval_tasks": len(suite.seeds)}
    resumed = checkpoints.load(out / checkpoints.CHECKPOINT_FILE, record)
    done, history, best, last_eval, eval_time, before, train_time = 0, [], None, 0, 0.0, 0.0, 0.0
    if resumed is not None:
        if resumed["iterations"] == iterations and (out / RUN_FILE).is_file():
            return json.loads((out / RUN_FILE).read_text())  # finished: kept as it is
        ts = _restore(ts, resumed["state"])
        done, history, best = resumed["iterations"], resumed["history"], resumed["best"]
        last_eval = resumed["last_eval"]
        eval_time, before, train_time = resumed["eval_time_s"], resumed["wall_time_s"], resumed["train_time_s"]
    _start_logs(out, done * per_iteration, history)
    start = time.perf_counter() - before
    bar = tqdm(total=iterations * per_iteration, initial=done * per_iteration, unit="step", unit_scale=True,
               dynamic_ncols=True, disable=not progress, desc=f"{BACKEND} {algo_name}")
    while done < iterations:
        n = min(chunk, iterations - done)
        train_rho = float(rho_at(done / iterations))
        algo = algo.replace(env_params=algo.env_params.replace(model=env.model.replace(rho=train_rho)))
        tick = time.perf_counter()
        ts = jax.block_until_ready(_run_chunk(algo, ts, n))
        train_time += time.perf_counter() - tick
        done += n
        steps = done * per_iteration
        bar.update(n * per_iteration)
        with (out / PROGRESS_FILE).open("a", newline="") as f:
            csv.writer(f).writerow([done // chunk, steps, train_rho, time.perf_counter() - start, train_time])
        evaluated = steps - last_eval >= eval_freq or done == iterations
        if evaluated:
            tick = time.perf_counter()
            agent = CompiledAgent.from_state(algo_name, algo, ts, env_id, rho)
            rows = run_suite(agent, suite, rho=validation_rho, success_threshold=hp["validation_threshold"],
                             substeps=hp["validation_substeps"])
            record_eval = {"timesteps": steps, "wall_time_s": tick - start, "train_rho": train_rho, **summarize(rows)}
            history.append(record_eval)
            with (out / EVAL_FILE).open("a", newline="") as f:
                csv.writer(f).writerow([record_eval[k] for k in EVAL_KEYS])
            score = (record_eval["success_rate"], record_eval["final_coverage_mean"])
            if best is None or score > best:
                best = score
                save_model(out / BEST_DIR, ts)
            last_eval = steps
            eval_time += time.perf_counter() - tick
            bar.set_postfix(success=f"{record_eval['success_rate']:.2f}", rho=f"{train_rho:.1e}")
        if evaluated or checkpoint_freq is not None:
            checkpoints.save(out / checkpoints.CHECKPOINT_FILE, record, {
                "iterations": done, "state": _leaves(ts), "history": history, "best": best, "last_eval": last_eval,
                "eval_time_s": eval_time, "train_time_s": train_time, "wall_time_s": time.perf_counter() - start})
    bar.close()
    wall = time.perf_counter() - start
    save_model(out, ts)
    steps = iterations * per_iteration
    summary = {
        "algo": algo_name,
        "backend": BACKEND,
        "env_id": env_id,
        "preset": base_preset(env_id),
        **({"hard_kind": hp["kind"], "train_task_seeds": _seed_range(hp["kind"], hp["train_tasks"])}
           if "kind" in hp else {}),
        "obs_type": "state",
        "rho": rho,
        "curriculum": rho_at.as_dict() if rho_start is not None else None,
        "seed": seed,
        "timesteps_requested": timesteps,
        "env_steps": steps,
        "iterations": iterations,
        "max_episode_steps": MAX_EPISODE_STEPS,
        "wall_time_s": wall,
        "eval_time_s": eval_time,
        "train_time_s": train_time,
        "steps_per_s": steps / wall,
        "train_steps_per_s": steps / train_time,
        "hyperparams": hp,
        "network_dtype": "float32",
        "eval_suite": suite.name,
        "eval_freq": eval_freq,
        "last_eval": history[-1],
        "best_eval_success_rate": best[0],
        "versions": {"python": platform.python_version(), "jax": jax.__version__, "rejax": _version(rejax),
                     "flax": flax.__version__, "numpy": np.__version__},
    }
    (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
    shutil.copy(out / RUN_FILE, out / BEST_DIR / RUN_FILE)
    write_choice(out, history, suite.name, hp["validation_threshold"] or F.Config().success_threshold, validation_rho,
                 hp["validation_substeps"])
    return summary


def _seed_range(kind: str, n: int) -> str:
    """The hard training tasks' seeds in words (``gymnax_env.hard_training_seeds``)."""
    from logpush_env.gymnax_env import hard_training_seeds

    seeds = hard_training_seeds(kind, n)
    return f"{seeds[0]}, {seeds[0] + 3}, ..., {seeds[-1]} (every third seed, {n} tasks)"


def _version(module) -> str:
    from importlib.metadata import version

    return version(module.__name__)


def _leaves(ts) -> list:
    """The arrays of rejax's training state as numpy (what a checkpoint stores)."""
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(ts)]


def _restore(skeleton, leaves):
    """A training state of ``skeleton``'s structure with the arrays ``leaves`` (``_leaves``)."""
    treedef = jax.tree_util.tree_structure(skeleton)
    return jax.tree_util.tree_unflatten(treedef, [jax.numpy.asarray(x) for x in leaves])


def _start_logs(out: Path, steps: int, history: list) -> None:
    """Fresh ``progress.csv`` and ``evaluations.csv`` for a new run; for a resumed one, the
    progress rows up to ``steps`` and the evaluations of ``history`` (what a kill left after
    the checkpoint is dropped, to be made again)."""
    rows = []
    if steps and (out / PROGRESS_FILE).is_file():
        with (out / PROGRESS_FILE).open(newline="") as f:
            rows = [r for r in list(csv.reader(f))[1:] if len(r) == len(PROGRESS_KEYS) and int(r[1]) <= steps]
    with (out / PROGRESS_FILE).open("w", newline="") as f:
        csv.writer(f).writerows([PROGRESS_KEYS, *rows])
    with (out / EVAL_FILE).open("w", newline="") as f:
        csv.writer(f).writerows([EVAL_KEYS, *([r[k] for k in EVAL_KEYS] for r in history)])
