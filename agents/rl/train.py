"""Training of PPO, SAC (or sb3-contrib's TQC or CrossQ) on a LogPush env id through the batched SB3 adapter.

``train(...)`` writes into ``out``: ``model.zip`` and ``vecnormalize.pkl`` (the
final model and its normalization statistics), ``run.json`` (settings,
hyperparameters, versions, wall time, env steps, last evaluation),
``evaluations.csv`` (the learning curve on the validation suite), ``best/`` (the
best model on that suite), ``progress.csv`` and TensorBoard event files, and the
checkpoint that a rerun with the same arguments resumes from (``agents.rl.resume``).
"""
from __future__ import annotations

import copy
import json
import platform
import shutil
import time
from pathlib import Path

import gymnasium
import jax
import numpy as np
import stable_baselines3
import torch
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize

from logpush_env.env import check_rho

from ..evaluation.runs import BEST_DIR, RUN_FILE, write_choice
from ..evaluation.suites import preset_of, standard_suite
from ..rho_curriculum import RhoCurriculum
from ..seed_sweep import positive_int
from .callbacks import ProgressBar, SuiteEvalCallback
from .curriculum import RhoCurriculumCallback
from .hyperparams import OWN_KEYS, algorithm_class, check_algo, hyperparams
from .policy import MODEL_FILE, NORMALIZER_FILE
from .resume import ResumeCheckpoint, restore
from .vec_env import LogPushSB3VecEnv


def make_training_env(env_id: str, n_envs: int, rho, seed: int, normalize: dict | None, reward_type: str,
                       obs_type: str = "state"):
    """The adapter with ``n_envs`` copies (seeds ``seed + i``), ``reward_type`` and
    ``obs_type``, wrapped in VecNormalize if asked."""
    env = LogPushSB3VecEnv(env_id, n_envs, rho=rho, seed=seed, reward_type=reward_type, obs_type=obs_type)
    return VecNormalize(env, **normalize) if normalize else env


def train(algo: str, env_id: str, timesteps: int, out, n_envs: int | None = None, seed: int = 0, rho=None,
          rho_start=None, curriculum_fraction: float = 0.5, overrides: dict | None = None,
          eval_freq: int | None = None, n_eval_tasks: int | None = None, checkpoint_freq: int | None = None,
          torch_threads: int = 1, progress: bool = True, obs_type: str = "state") -> dict:
    """Train ``algo`` ("ppo", "sac", or sb3-contrib's "tqc" or "crossq") on ``env_id`` for ``timesteps`` env steps (all copies
    together) at ``rho`` (N m; the preset's by default).  ``rho_start`` turns on the rho
    curriculum: rho falls geometrically from ``rho_start`` to ``rho`` over the first
    ``curriculum_fraction`` of training.  Evaluation runs every ``eval_freq`` steps (default
    timesteps / 20) on the validation suite at ``rho``.  ``obs_type``: the env's observation
    (``state``, ``pixels`` or ``environment_state_agent_pos``; the preset's policy changes with
    it, see ``agents.rl.hyperparams``).  A checkpoint after every evaluation and every
    ``checkpoint_freq`` env steps; rerun on the same ``out``, it resumes from the last (a
    finished run is returned as stored).  Returns the run summary (run.json)."""
    algo = check_algo(algo)
    preset = preset_of(env_id)
    timesteps = positive_int("timesteps", timesteps)
    hp = hyperparams(algo, env_id, overrides, obs_type)
    if n_envs is not None:
        hp["n_envs"] = positive_int("n_envs", n_envs)
    seed = int(seed)
    rho = check_rho(rho) if rho is not None else None
    curriculum = None
    if rho_start is not None:
        from logpush_env.params import preset as preset_params

        curriculum = RhoCurriculum(rho_start, rho if rho is not None else preset_params(preset).rho,
                                   curriculum_fraction)
    eval_freq = positive_int("eval_freq", eval_freq) if eval_freq is not None else max(timesteps // 20, 1)
    suite = standard_suite(env_id, "validation", n_eval_tasks)
    torch.set_num_threads(positive_int("torch_threads", torch_threads))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    kwargs = {k: v for k, v in hp.items() if k not in OWN_KEYS}
    env = make_training_env(env_id, hp["n_envs"], curriculum.start if curriculum else rho, seed, hp["normalize"],
                            hp["reward_type"], obs_type)
    target_rho = float(curriculum.end) if curriculum else env.get_attr("rho")[0]
    record = {"algo": algo, "env_id": env_id, "timesteps": timesteps, "seed": seed, "rho": target_rho,
              "curriculum": curriculum.as_dict() if curriculum else None, "hyperparams": copy.deepcopy(hp),
              "obs_type": obs_type,
              "eval_freq": eval_freq, "eval_suite": suite.name, "eval_tasks": len(suite.seeds)}
    restored = restore(out, record, env, algorithm_class(algo), kwargs.get("device", "cpu"))
    resumed = restored[2] if restored else None
    if resumed and resumed["num_timesteps"] >= timesteps and (out / RUN_FILE).is_file():
        return json.loads((out / RUN_FILE).read_text())  # finished: kept as it is
    if restored:
        model, env = restored[0], restored[1]
    else:
        model = algorithm_class(algo)(hp["policy"], env, seed=seed, verbose=0, **{"device": "cpu", **kwargs})  # --hp device=cuda
    model.set_logger(configure(str(out), ["csv", "tensorboard"]))
    bar = ProgressBar(timesteps) if progress else None
    evaluator = SuiteEvalCallback(suite, target_rho, eval_freq, out, bar, obs_type, resumed)
    every = positive_int("checkpoint_freq", checkpoint_freq) if checkpoint_freq is not None else None
    callbacks = [evaluator, ResumeCheckpoint(out, record, evaluator, every, evaluator.before)]
    if curriculum:
        callbacks.insert(0, RhoCurriculumCallback(curriculum, timesteps))
    if bar:
        callbacks.insert(0, bar)

    start = time.perf_counter() - evaluator.before
    model.learn(total_timesteps=timesteps - model.num_timesteps, callback=CallbackList(callbacks),
                reset_num_timesteps=restored is None)
    wall = time.perf_counter() - start
    model.save(out / MODEL_FILE)
    if hp["normalize"]:
        env.save(str(out / NORMALIZER_FILE))
    summary = {
        "algo": algo,
        "env_id": env_id,
        "preset": preset,
        "obs_type": obs_type,
        "rho": target_rho,
        "curriculum": curriculum.as_dict() if curriculum else None,
        "seed": seed,
        "timesteps_requested": timesteps,
        "env_steps": int(model.num_timesteps),
        "wall_time_s": wall,
        "steps_per_s": model.num_timesteps / wall,
        "hyperparams": hp,
        "eval_suite": suite.name,
        "eval_freq": eval_freq,
        "last_eval": evaluator.history[-1] if evaluator.history else None,
        "best_eval_success_rate": evaluator.best[0] if evaluator.best else None,
        "torch_threads": torch.get_num_threads(),
        "versions": {
            "python": platform.python_version(),
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
            "jax": jax.__version__,
            "gymnasium": gymnasium.__version__,
            "numpy": np.__version__,
        },
    }
    text = json.dumps(summary, indent=2, default=str)
    (out / RUN_FILE).write_text(text)
    if (out / BEST_DIR).is_dir():
        shutil.copy(out / RUN_FILE, out / BEST_DIR / RUN_FILE)
        write_choice(out, evaluator.history, suite.name)
    return summary
