"""Hyperparameters of the compiled model-free learners (rejax's PPO and SAC, trained in one
program with the env): defaults per algorithm, presets per env id, checks.

Override any key with ``--hp key=value`` (a Python literal).  Keys of our own:

- ``n_envs``: env copies stepped together (rejax's ``num_envs``).
- ``hidden``: hidden layer widths (actor and critic); ``activation``: a ``flax.linen``
  activation name (``tanh``, ``relu``, ``swish``).
- ``log_std_init``: PPO's initial log standard deviation of its Gaussian actions (rejax
  starts at 0, i.e. std 1 on actions in [-1, 1]; SB3's push-T preset starts at -0.5).
- ``reward_type``: the training reward, one of ``functional.REWARD_TYPES``.
- ``success_threshold``: the coverage that ends a training episode as a success (0.95;
  above gym-pusht's 0.95 it leaves a margin for the other world).
- ``rho_start``: the rho curriculum's start (N m) when ``train`` gets none (None: constant rho).
- ``randomise``: domain randomisation, {parameter: [low, high]} (``logpush_env.randomisation``;
  not rho), each training episode on its own draw.
- ``validation_rho``, ``validation_substeps``, ``validation_threshold``: the model and the
  success coverage of the validation episodes that choose ``best/`` (None: the run's rho,
  0.95); 1e-8 and 8 are the near-hard check (docs/gym_pusht.md).
- ``kind``, ``train_tasks`` (the hard env ``logpush_env/PushTHard-v0`` only): the hard task
  kind the run trains on (``obstacle``, ``wall``, ``slot``; one policy per kind) and the number
  of pre-drawn training tasks of that kind every reset draws from (``gymnax_env.hard_bank``);
  the validation suite is then ``hard_<kind>/validation``.

Every other key is rejax's, passed to ``PPO.create`` / ``SAC.create`` as it is (PPO:
``num_steps``, ``num_minibatches``, ``num_epochs``, ``learning_rate``, ``gamma``,
``gae_lambda``, ``clip_eps``, ``vf_coef``, ``ent_coef``, ``max_grad_norm``,
``normalize_observations``, ``normalize_rewards``; SAC: ``buffer_size``, ``fill_buffer``,
``batch_size``, ``num_epochs`` (gradient steps per env step of all copies),
``learning_rate``, ``gamma``, ``polyak``, ``target_update_freq``, ``normalize_observations``).
"""
from __future__ import annotations

import copy
import math

from logpush_env.functional import REWARD_TYPES
from logpush_env.hard_tasks import KINDS
from logpush_env.registration import ENV_IDS, HARD_ID

from ..seed_sweep import positive_int

ALGOS = ("ppo", "sac")
BACKEND = "rejax"  # run.json's ``backend``: the library that ran the learner
OWN_KEYS = ("n_envs", "hidden", "activation", "log_std_init", "reward_type", "success_threshold", "rho_start",
            "randomise", "validation_rho", "validation_substeps", "validation_threshold", "kind", "train_tasks")
ACTIVATIONS = ("tanh", "relu", "swish", "elu")

_COMMON = dict(activation="tanh", reward_type="progress", success_threshold=0.95, rho_start=None, randomise=None,
               validation_rho=None, validation_substeps=1, validation_threshold=None, gamma=0.99,
               normalize_observations=True)
# SAC: SB3's push-T preset (agents/rl/hyperparams.py: 128 copies, 8 updates of batch 256 per
# step of all copies, 64 x 64, gamma 0.98, tau 0.02, lr 1e-3).
# PPO: SB3's push-T preset (agents/rl/hyperparams.py: 8,192 steps per update, lr 5e-4, no
# entropy bonus, log std -0.5) as 256 copies x 32 steps, with smaller nets and fewer gradient
# steps, since on a CPU the updates, not the env, take the time (the benchmark: 10 epochs of
# 16 minibatches with 256 x 256 spent 88% of an iteration in them).  Push-T, seed 0, beside
# other jobs: SB3's settings (256 x 256, 10 epochs x 16 minibatches) reached validation
# success 0.64 at 2M steps in 620 s; these (128 x 128, 5 epochs x 8 minibatches) 0.52 at 10.5M
# in 600 s and 1.00 at 21M, then fell to 0.06 at 22.6M without gradient clipping, hence SB3's
# max_grad_norm 0.5 (docs/rl.md#compiled-model-free-rl-rejax).
DEFAULTS = {
    "ppo": dict(_COMMON, n_envs=256, num_steps=32, num_minibatches=8, num_epochs=5, hidden=(128, 128),
                learning_rate=5e-4, log_std_init=-0.5, gae_lambda=0.95, clip_eps=0.2, vf_coef=0.5, ent_coef=0.0,
                max_grad_norm=0.5, normalize_rewards=True),
    "sac": dict(_COMMON, n_envs=128, hidden=(64, 64), buffer_size=1_000_000, fill_buffer=10_000, batch_size=256,
                num_epochs=8, learning_rate=1e-3, gamma=0.98, polyak=0.98, target_update_freq=1),
}
PRESETS = {**{env_id: {} for env_id in ENV_IDS}, HARD_ID: dict(kind="obstacle", train_tasks=1024)}


def check_algo(algo: str) -> str:
    """``algo`` lower-cased, or a ValueError naming it."""
    name = str(algo).lower()
    if name not in ALGOS:
        raise ValueError(f"unknown algo {algo!r} for the {BACKEND} backend; choose one of {list(ALGOS)}")
    return name


def hyperparams(algo: str, env_id: str, overrides: dict | None = None) -> dict:
    """The defaults of ``algo`` with the preset of ``env_id`` and ``overrides``, checked (a
    ValueError names a bad key or value)."""
    algo = check_algo(algo)
    if env_id not in PRESETS:
        raise ValueError(f"unknown env id {env_id!r}; choose one of {sorted(PRESETS)}")
    hp = copy.deepcopy({**DEFAULTS[algo], **PRESETS[env_id]})
    unknown = sorted(set(overrides or {}) - set(hp))
    if unknown:
        raise ValueError(f"unknown {BACKEND} {algo} hyperparameter(s) {unknown}; known: {sorted(hp)}")
    hp.update(copy.deepcopy(overrides or {}))
    _check(algo, hp)
    hp["hidden"] = tuple(hp["hidden"])
    return hp


def rejax_config(algo: str, hp: dict) -> dict:
    """The keywords of rejax's ``create`` for ``algo`` with the hyperparameters ``hp`` (without
    the env).  rejax's SAC reads its layer widths from the top level, its PPO from ``agent_kwargs``."""
    config = {k: v for k, v in hp.items() if k not in OWN_KEYS}
    config["num_envs"] = hp["n_envs"]
    config["agent_kwargs"] = dict(activation=hp["activation"])
    widths = tuple(hp["hidden"])
    if algo == "sac":
        config["hidden_layer_sizes"] = widths
    else:
        config["agent_kwargs"]["hidden_layer_sizes"] = widths
    return config


def _check(algo: str, hp: dict) -> None:
    positive_int("n_envs", hp["n_envs"])
    for key in ("num_steps", "num_minibatches", "num_epochs", "batch_size", "buffer_size", "target_update_freq"):
        if key in hp:
            positive_int(key, hp[key])
    if "fill_buffer" in hp and (isinstance(hp["fill_buffer"], bool) or not isinstance(hp["fill_buffer"], int)
                                or hp["fill_buffer"] < 0):
        raise ValueError(f"fill_buffer must be an integer >= 0, got {hp['fill_buffer']!r}")
    if algo == "ppo" and (hp["n_envs"] * hp["num_steps"]) % hp["num_minibatches"]:
        raise ValueError(f"num_minibatches ({hp['num_minibatches']!r}) must divide n_envs x num_steps "
                         f"({hp['n_envs']} x {hp['num_steps']})")
    if not _finite(hp["learning_rate"]) or hp["learning_rate"] <= 0:
        raise ValueError(f"learning_rate must be a finite number > 0, got {hp['learning_rate']!r}")
    for key in ("gamma", "gae_lambda", "polyak"):
        if key in hp and (not _finite(hp[key]) or not 0 <= hp[key] <= 1):
            raise ValueError(f"{key} must be in [0, 1], got {hp[key]!r}")
    for key in ("clip_eps", "vf_coef", "ent_coef"):
        if key in hp and (not _finite(hp[key]) or hp[key] < 0):
            raise ValueError(f"{key} must be a finite number >= 0, got {hp[key]!r}")
    if "max_grad_norm" in hp and (not isinstance(hp["max_grad_norm"], (int, float)) or not hp["max_grad_norm"] > 0):
        raise ValueError(f"max_grad_norm must be a number > 0 (inf: no clipping), got {hp['max_grad_norm']!r}")
    if "log_std_init" in hp and not _finite(hp["log_std_init"]):
        raise ValueError(f"log_std_init must be a finite number, got {hp['log_std_init']!r}")
    for key in ("rho_start", "validation_rho"):
        if hp[key] is not None and (not _finite(hp[key]) or hp[key] <= 0):
            raise ValueError(f"{key} must be a finite number > 0 or None, got {hp[key]!r}")
    positive_int("validation_substeps", hp["validation_substeps"])
    if not _finite(hp["success_threshold"]) or not 0 < hp["success_threshold"] <= 1:
        raise ValueError(f"success_threshold must be in (0, 1], got {hp['success_threshold']!r}")
    if hp["validation_threshold"] is not None and (not _finite(hp["validation_threshold"])
                                                   or not 0 < hp["validation_threshold"] <= 1):
        raise ValueError(f"validation_threshold must be in (0, 1] or None, got {hp['validation_threshold']!r}")
    if hp["randomise"] is not None and not isinstance(hp["randomise"], dict):
        raise ValueError(f"randomise must be a dict {{parameter: (low, high)}} or None, got {hp['randomise']!r}")
    if not (isinstance(hp["hidden"], (tuple, list)) and hp["hidden"]):
        raise ValueError(f"hidden must be a non-empty list of layer widths, got {hp['hidden']!r}")
    for width in hp["hidden"]:
        positive_int("hidden width", width)
    if hp["activation"] not in ACTIVATIONS:
        raise ValueError(f"unknown activation {hp['activation']!r}; choose one of {list(ACTIVATIONS)}")
    if hp["reward_type"] not in REWARD_TYPES:
        raise ValueError(f"unknown reward_type {hp['reward_type']!r}; choose one of {list(REWARD_TYPES)}")
    for key in ("normalize_observations", "normalize_rewards"):
        if key in hp and not isinstance(hp[key], bool):
            raise ValueError(f"{key} must be True or False, got {hp[key]!r}")
    if "kind" in hp and hp["kind"] not in KINDS:
        raise ValueError(f"unknown hard task kind {hp['kind']!r}; choose one of {list(KINDS)}")
    if "train_tasks" in hp:
        positive_int("train_tasks", hp["train_tasks"])


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
