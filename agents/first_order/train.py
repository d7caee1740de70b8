"""Training of SHAC or APG on a LogPush env id; on the hard env (``logpush_env/PushTHard-v0``)
on one task kind's world, from the compiled PPO's bank of training tasks (``--hp kind=wall``,
``train_tasks``; ``iteration``), validated on ``hard_<kind>/validation``.

``train(...)`` writes into ``out`` the SB3 runs' layout: ``actor.eqx`` and ``normalizer.npz``
(the final model), ``run.json`` (settings, hyperparameters, versions, wall time, env steps,
last evaluation), ``evaluations.csv`` (the learning curve on the validation suite), ``best/``
(the best actor on that suite) and ``progress.csv`` (one line per iteration: loss, gradient
norm, critic loss, mean reward, episodes and successes).

``checkpoint.pkl`` (``agents.checkpoints``) is written after every evaluation and every
``checkpoint_freq`` env steps: the whole training state (actor, critic and target critic,
both optimisers' states, the normaliser, the copies' env states and task keys, the PRNG
key), the iteration, the evaluation history and the best score.  The same ``train`` rerun on
the same ``out`` resumes from it, and on CPU ends with the same actor, to the bit, as a run
never stopped; a finished run is returned as stored.
"""
from __future__ import annotations

import csv
import json
import math
import platform
import shutil
import time
from pathlib import Path

import equinox
import jax
import jax.numpy as jnp
import numpy as np
import optax
from tqdm import tqdm

from logpush_env import functional as F
from logpush_env.params import preset as preset_params
from logpush_env.registration import HARD_ID, MAX_EPISODE_STEPS

from .. import checkpoints
from ..evaluation.evaluate import run_suite, summarize
from ..evaluation.runs import BEST_DIR, EVAL_FILE, EVAL_KEYS, RUN_FILE, write_choice
from ..evaluation.suites import PRESET_ENV, base_preset, standard_suite
from ..rho_curriculum import RhoCurriculum
from ..seed_sweep import positive_int
from ..train_args import check_run, checked_randomise, target_rho
from .agent import FirstOrderAgent, save_model
from .hyperparams import check_algo, hyperparams
from .iteration import Spec, init_state, iteration

PROGRESS_FILE = "progress.csv"
PROGRESS_KEYS = ("iteration", "env_steps", "train_rho", "actor_loss", "grad_norm", "critic_loss", "reward_mean",
                 "episodes", "successes")


def schedule(rho: float, rho_start, fraction: float):
    """rho (N m) as a function of training progress in [0, 1]: constant, or the SB3 runs'
    geometric curriculum (``agents.rho_curriculum``) from ``rho_start``."""
    if rho_start is None:
        return lambda progress: rho
    return RhoCurriculum(rho_start, rho, fraction)


def check_train_args(algo, env_id, timesteps, n_envs, seed, rho, obs_type, overrides):
    """Checked (algo, preset name, timesteps, hyperparameters, target rho); a ValueError names a bad value."""
    algo = check_algo(algo)
    base_id = PRESET_ENV[base_preset(env_id)] if env_id == HARD_ID else env_id  # the hard env: its preset's checks
    preset, timesteps, overrides = check_run(base_id, timesteps, n_envs, seed, obs_type, overrides,
                                             "first-order learners")
    hp = hyperparams(env_id, overrides)
    for key in ("randomise", "validation_randomise"):
        hp[key] = checked_randomise(preset, key, hp[key])
    rho = target_rho(preset, rho)
    return algo, preset, timesteps, hp, rho


def train(algo: str, env_id: str, timesteps: int, out, n_envs: int | None = None, seed: int = 0, rho=None,
          rho_start=None, curriculum_fraction: float = 0.5, overrides: dict | None = None,
          eval_freq: int | None = None, n_eval_tasks: int | None = None, progress: bool = True,
          obs_type: str = "state", checkpoint_freq: int | None = None) -> dict:
    """Train ``algo`` ("shac" or "apg") on ``env_id`` for at least ``timesteps`` env steps (whole
    iterations of n_envs x window steps) at ``rho`` (N m; the preset's by default), or from
    ``rho_start`` (default: the preset's ``rho_start`` if above ``rho``) down to ``rho`` over the first
    ``curriculum_fraction`` of training.
    Evaluation every ``eval_freq`` env steps (default timesteps / 20) and at the end, on the
    validation suite at ``rho``; a checkpoint after each and every ``checkpoint_freq`` env
    steps (module docstring).  Returns the run summary (run.json)."""
    algo, preset, timesteps, hp, rho = check_train_args(algo, env_id, timesteps, n_envs, seed, rho, obs_type,
                                                        overrides)
    seed = int(seed)
    if rho_start is None and hp["rho_start"] is not None and hp["rho_start"] > rho:
        rho_start = hp["rho_start"]  # the preset's curriculum, when it lowers rho
    rho_at = schedule(rho, rho_start, curriculum_fraction)
    eval_freq = positive_int("eval_freq", eval_freq) if eval_freq is not None else max(timesteps // 20, 1)
    suite = standard_suite(env_id, "validation", n_eval_tasks, hp.get("kind"))  # hard: the kind's tasks
    validation_rho = rho if hp["validation_rho"] is None else hp["validation_rho"]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    per_iteration = hp["n_envs"] * hp["window"]
    iterations = math.ceil(timesteps / per_iteration)
    checkpoint_freq = positive_int("checkpoint_freq", checkpoint_freq) if checkpoint_freq is not None else None
    spec = Spec.create(preset_params(preset), algo, hp, MAX_EPISODE_STEPS, iterations)
    state = init_state(spec, jnp.asarray(seed))
    record = {"algo": algo, "env_id": env_id, "timesteps": timesteps, "seed": seed, "rho": rho,
              "curriculum": rho_at.as_dict() if rho_start is not None else None, "hyperparams": hp,
              "eval_freq": eval_freq, "eval_suite": suite.name, "eval_tasks": len(suite.seeds)}
    resumed = checkpoints.load(out / checkpoints.CHECKPOINT_FILE, record)
    first, steps, last_eval, last_checkpoint, history, best, eval_time, before = 0, 0, 0, 0, [], None, 0.0, 0.0
    if resumed is not None:
        if resumed["iteration"] == iterations - 1 and (out / RUN_FILE).is_file():
            return json.loads((out / RUN_FILE).read_text())  # finished: kept as it is
        state = _restore(state, resumed["state"])
        first, steps, history, best = resumed["iteration"] + 1, resumed["steps"], resumed["history"], resumed["best"]
        last_eval, last_checkpoint, eval_time, before = (resumed["last_eval"], steps, resumed["eval_time_s"],
                                                         resumed["wall_time_s"])
    _start_logs(out, first, history)
    log = (out / PROGRESS_FILE).open("a", newline="")
    writer = csv.writer(log)
    start = time.perf_counter() - before
    bar = tqdm(total=iterations * per_iteration, initial=steps, unit="step", unit_scale=True, dynamic_ncols=True,
               disable=not progress)
    for i in range(first, iterations):
        train_rho = float(rho_at(steps / (iterations * per_iteration)))
        state, metrics = iteration(spec, state, jnp.asarray(train_rho))
        steps += per_iteration
        writer.writerow([i, steps, train_rho] + [float(metrics[k]) for k in PROGRESS_KEYS[3:]])
        bar.update(per_iteration)
        evaluated = steps - last_eval >= eval_freq or i == iterations - 1
        if evaluated:
            tick = time.perf_counter()
            agent = FirstOrderAgent(state.actor, state.norm, env_id, rho, hp.get("kind"))
            record_eval = {"timesteps": steps, "wall_time_s": tick - start, "train_rho": train_rho,
                           **summarize(run_suite(agent, suite, rho=validation_rho, success_threshold=hp["validation_threshold"],
                                                 randomise=hp["validation_randomise"],
                                                 substeps=hp["validation_substeps"]))}
            history.append(record_eval)
            with (out / EVAL_FILE).open("a", newline="") as f:
                csv.writer(f).writerow([record_eval[k] for k in EVAL_KEYS])
            score = (record_eval["success_rate"], record_eval["final_coverage_mean"])
            if best is None or score > best:
                best = score
                save_model(out / BEST_DIR, state.actor, state.norm)
            last_eval = steps
            eval_time += time.perf_counter() - tick
            bar.set_postfix(success=f"{record_eval['success_rate']:.2f}", loss=f"{float(metrics['actor_loss']):.3g}",
                            rho=f"{train_rho:.1e}")
        if evaluated or (checkpoint_freq is not None and steps - last_checkpoint >= checkpoint_freq):
            log.flush()
            checkpoints.save(out / checkpoints.CHECKPOINT_FILE, record, {
                "iteration": i, "steps": steps, "state": _leaves(state), "history": history, "best": best,
                "last_eval": last_eval, "eval_time_s": eval_time, "wall_time_s": time.perf_counter() - start})
            last_checkpoint = steps
    bar.close()
    log.close()
    wall = time.perf_counter() - start
    save_model(out, state.actor, state.norm)
    summary = {
        "algo": algo,
        "env_id": env_id,
        "preset": preset,
        **({"hard_kind": hp["kind"], "train_tasks": hp["train_tasks"]} if "kind" in hp else {}),
        "obs_type": "state",
        "rho": rho,
        "curriculum": rho_at.as_dict() if rho_start is not None else None,
        "seed": seed,
        "timesteps_requested": timesteps,
        "env_steps": steps,
        "iterations": iterations,
        "wall_time_s": wall,
        "eval_time_s": eval_time,
        "steps_per_s": steps / wall,
        "hyperparams": hp,
        "network_dtype": "float64",
        "eval_suite": suite.name,
        "eval_freq": eval_freq,
        "last_eval": history[-1],
        "best_eval_success_rate": best[0],
        "versions": {
            "python": platform.python_version(),
            "jax": jax.__version__,
            "equinox": equinox.__version__,
            "optax": optax.__version__,
            "numpy": np.__version__,
        },
    }
    (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
    shutil.copy(out / RUN_FILE, out / BEST_DIR / RUN_FILE)
    write_choice(out, history, suite.name, hp["validation_threshold"] or F.Config().success_threshold, validation_rho,
                 hp["validation_substeps"])
    return summary


def _leaves(state):
    """The arrays of a TrainState as numpy (what a checkpoint stores)."""
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(equinox.filter(state, equinox.is_array))]


def _restore(skeleton, leaves):
    """A TrainState of ``skeleton``'s structure with the arrays ``leaves`` (``_leaves``)."""
    arrays, static = equinox.partition(skeleton, equinox.is_array)
    treedef = jax.tree_util.tree_structure(arrays)
    return equinox.combine(jax.tree_util.tree_unflatten(treedef, [jnp.asarray(x) for x in leaves]), static)


def _start_logs(out: Path, first: int, history: list) -> None:
    """Fresh ``progress.csv`` and ``evaluations.csv`` for a new run; for a resumed one, the
    progress rows of the iterations before ``first`` and the evaluations of ``history`` (what
    a kill left after the checkpoint is dropped, to be made again)."""
    rows = []
    if first and (out / PROGRESS_FILE).is_file():
        with (out / PROGRESS_FILE).open(newline="") as f:
            rows = [r for r in list(csv.reader(f))[1:] if len(r) == len(PROGRESS_KEYS) and int(r[0]) < first]
    with (out / PROGRESS_FILE).open("w", newline="") as f:
        csv.writer(f).writerows([PROGRESS_KEYS, *rows])
    with (out / EVAL_FILE).open("w", newline="") as f:
        csv.writer(f).writerows([EVAL_KEYS, *([r[k] for k in EVAL_KEYS] for r in history)])
