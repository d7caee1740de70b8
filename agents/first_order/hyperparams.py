"""Hyperparameters of the first-order learners: defaults, one preset per env id, checks.

Override any key with ``--hp key=value`` (a Python literal).  Keys:

- ``n_envs``: copies rolled out together; ``window``: steps per differentiated window.
- ``gamma``, ``lam``: discount and TD(lambda) weight (critic targets).
- ``actor_lr``, ``critic_lr``: Adam step sizes; ``betas``: Adam's (b1, b2); ``grad_clip``:
  global-norm clip of each gradient.
- ``hidden``, ``critic_hidden``: hidden layer widths of actor and critic; ``activation``:
  ``tanh`` or ``elu`` (both networks).
- ``stochastic``: tanh-squashed Gaussian actions in training (else deterministic tanh);
  ``log_std_init``: initial log standard deviation of the Gaussian (pre-tanh).
- ``critic_iters``, ``critic_batches``: critic epochs per iteration and minibatches per epoch;
  ``target_alpha``: share of the old target critic kept at each soft update.
- ``truncation``: APG only, cut the gradient (stop_gradient on the state) every this many
  steps (None: never).
- ``reward_type``: the training reward, one of ``functional.REWARD_TYPES``.
- ``rho_start``: the rho curriculum's start (N m) when ``train`` gets none (None: no curriculum).
- ``lr_schedule``: ``constant``, or ``linear``: the actor's step size falls linearly to 0 over
  the run (Xu et al.'s SHAC does so), so that the last iterate is not one step of a late jump.
- ``success_threshold``: the coverage at which a training episode succeeds and ends (the
  success bonus): above the evaluation's 0.95, the policy learns to place the T with margin.
- ``wall_penalty``: weight of the actor loss's penalty on commands past the workspace edge,
  per step, sum over axes of (overshoot / u_max)^2 (0: none; ``iteration.wall_overshoot``).
- ``validation_threshold``: the coverage at which validation episodes succeed and end, and so
  the success that ``evaluations.csv`` records and ``best/`` is chosen by (None: the
  evaluation's 0.95); above 0.95, the choice favours actors that place the T with margin.
- ``validation_randomise``: the validation suite's tasks each on a model drawn from these
  ranges ({parameter: [low, high]}, not rho; the same draws at every evaluation), so that
  ``best/`` is chosen for robustness to the model (None: the nominal model).
- ``validation_rho``, ``validation_substeps``: the model that validation episodes (and so
  the choice of ``best/``) run on: rho (N m; None: the run's rho) and substeps
  (``ModelParams``).  1e-8 and 8 are the near-hard check: no force at a distance and no
  contact through a corner's tangent, so ``best/`` is an actor that pushes the block.
- ``forward_rho``, ``forward_substeps``: the rollout's states follow the model at this rho
  (N m) with these substeps, while the actor's gradient flows through the schedule's
  smoothed step at the same states (``iteration.surrogate_step``; None: the smoothed step
  throughout).  1e-8 and 4: training meets neither force at a distance nor contact through a
  tangent, which the smoothed step has and gym-pusht has not.
- ``randomise``: domain randomisation of the training copies, {parameter: [low, high]}
  (``logpush_env.randomisation``; not rho, which the schedule sets): each copy draws its
  parameters anew with each task.  Validation runs on the nominal model.  None: no randomisation.
- ``kind``, ``train_tasks`` (the hard env ``logpush_env/PushTHard-v0`` only): the hard task
  kind trained on (``obstacle``, ``wall``, ``slot``; one policy per kind) and the size of the
  bank of training tasks every reset draws from (``gymnax_env.hard_bank``, the compiled PPO's);
  the validation suite is then ``hard_<kind>/validation``.
"""
from __future__ import annotations

import copy
import math

from logpush_env.functional import REWARD_TYPES
from logpush_env.hard_tasks import KINDS
from logpush_env.registration import ENV_IDS, HARD_ID

from ..seed_sweep import positive_int

ALGOS = ("shac", "apg")
ACTIVATIONS = ("tanh", "elu")
LR_SCHEDULES = ("constant", "linear")
DEFAULTS = dict(
    n_envs=64,
    window=32,
    gamma=0.99,
    lam=0.95,
    actor_lr=2e-3,
    critic_lr=1e-3,
    betas=(0.7, 0.95),
    grad_clip=1.0,
    hidden=(128, 128),
    critic_hidden=(64, 64),
    activation="tanh",
    stochastic=True,
    log_std_init=-1.0,
    critic_iters=4,  # SHAC's 16 epochs cost 10x the rollout on a CPU
    critic_batches=4,
    target_alpha=0.2,
    truncation=None,
    reward_type="dense",
    rho_start=None,
    wall_penalty=1.0,
    success_threshold=0.95,
    lr_schedule="constant",
    validation_threshold=None,
    validation_randomise=None,
    validation_rho=None,
    validation_substeps=1,
    forward_rho=None,
    forward_substeps=1,
    randomise=None,
)
# Box, seed 0, validation success: APG at rho 1e-4 at most 2% after 2.5M steps; SHAC from
# rho_start 1e-2 over half of 2.5M steps 75% at 0.5M, 100% from 1.5M on (over half of 1.5M:
# 0% for seeds 0 and 1).  The 5-seed box sweep at 2.5M: test success 1, 1, 0.13, 1, 0; the
# push-T presets got no tuning (docs/first_order.md).
PRESETS = {**{env_id: dict(rho_start=1e-2) for env_id in ENV_IDS},
           HARD_ID: dict(rho_start=1e-2, kind="obstacle", train_tasks=1024)}  # the compiled PPO's kind and bank


def check_algo(algo: str) -> str:
    """``algo`` lower-cased, or a ValueError naming it."""
    name = str(algo).lower()
    if name not in ALGOS:
        raise ValueError(f"unknown first-order algo {algo!r}; choose one of {list(ALGOS)}")
    return name


def hyperparams(env_id: str, overrides: dict | None = None) -> dict:
    """The preset of ``env_id`` with ``overrides``, checked (a ValueError names a bad key or value)."""
    if env_id not in PRESETS:
        raise ValueError(f"unknown env id {env_id!r}; choose one of {sorted(PRESETS)}")
    hp = copy.deepcopy({**DEFAULTS, **PRESETS[env_id]})
    unknown = sorted(set(overrides or {}) - set(hp))
    if unknown:
        raise ValueError(f"unknown first-order hyperparameter(s) {unknown} for {env_id}; known: {sorted(hp)}")
    hp.update(overrides or {})
    _check(hp)
    for key in ("betas", "hidden", "critic_hidden"):
        hp[key] = tuple(hp[key])
    return hp


def _check(hp: dict) -> None:
    for key in ("n_envs", "window", "critic_iters", "critic_batches"):
        positive_int(key, hp[key])
    if hp["truncation"] is not None:
        positive_int("truncation", hp["truncation"])
    if hp["rho_start"] is not None and (not _finite(hp["rho_start"]) or hp["rho_start"] <= 0):
        raise ValueError(f"rho_start must be a finite number > 0 or None, got {hp['rho_start']!r}")
    for key in ("actor_lr", "critic_lr", "grad_clip"):
        if not _finite(hp[key]) or hp[key] <= 0:
            raise ValueError(f"{key} must be a finite number > 0, got {hp[key]!r}")
    if hp["validation_threshold"] is not None and (not _finite(hp["validation_threshold"])
                                                   or not 0 < hp["validation_threshold"] <= 1):
        raise ValueError(f"validation_threshold must be in (0, 1] or None, got {hp['validation_threshold']!r}")
    if hp["validation_rho"] is not None and (not _finite(hp["validation_rho"]) or hp["validation_rho"] <= 0):
        raise ValueError(f"validation_rho must be a finite number > 0 or None, got {hp['validation_rho']!r}")
    positive_int("validation_substeps", hp["validation_substeps"])
    if hp["forward_rho"] is not None and (not _finite(hp["forward_rho"]) or hp["forward_rho"] <= 0):
        raise ValueError(f"forward_rho must be a finite number > 0 or None, got {hp['forward_rho']!r}")
    positive_int("forward_substeps", hp["forward_substeps"])
    if hp["forward_substeps"] != 1 and hp["forward_rho"] is None:
        raise ValueError("forward_substeps needs forward_rho (the surrogate step's forward model)")
    for key in ("randomise", "validation_randomise"):
        if hp[key] is not None and not isinstance(hp[key], dict):
            raise ValueError(f"{key} must be a dict {{parameter: (low, high)}} or None, got {hp[key]!r}")
    if hp["lr_schedule"] not in LR_SCHEDULES:
        raise ValueError(f"unknown lr_schedule {hp['lr_schedule']!r}; choose one of {list(LR_SCHEDULES)}")
    if not _finite(hp["success_threshold"]) or not 0 < hp["success_threshold"] <= 1:
        raise ValueError(f"success_threshold must be in (0, 1], got {hp['success_threshold']!r}")
    if not _finite(hp["wall_penalty"]) or hp["wall_penalty"] < 0:
        raise ValueError(f"wall_penalty must be a finite number >= 0, got {hp['wall_penalty']!r}")
    for key in ("gamma", "lam", "target_alpha"):
        if not _finite(hp[key]) or not 0 <= hp[key] <= 1:
            raise ValueError(f"{key} must be in [0, 1], got {hp[key]!r}")
    if not _finite(hp["log_std_init"]):
        raise ValueError(f"log_std_init must be a finite number, got {hp['log_std_init']!r}")
    betas = hp["betas"]
    if not (isinstance(betas, (tuple, list)) and len(betas) == 2 and all(_finite(b) and 0 <= b < 1 for b in betas)):
        raise ValueError(f"betas must be two numbers in [0, 1), got {betas!r}")
    for key in ("hidden", "critic_hidden"):
        if not (isinstance(hp[key], (tuple, list)) and hp[key]):
            raise ValueError(f"{key} must be a non-empty list of layer widths, got {hp[key]!r}")
        for width in hp[key]:
            positive_int(f"{key} width", width)
    if hp["activation"] not in ACTIVATIONS:
        raise ValueError(f"unknown activation {hp['activation']!r}; choose one of {list(ACTIVATIONS)}")
    if not isinstance(hp["stochastic"], bool):
        raise ValueError(f"stochastic must be True or False, got {hp['stochastic']!r}")
    if hp["reward_type"] not in REWARD_TYPES:
        raise ValueError(f"unknown reward_type {hp['reward_type']!r}; choose one of {list(REWARD_TYPES)}")
    if "kind" in hp and hp["kind"] not in KINDS:
        raise ValueError(f"unknown hard task kind {hp['kind']!r}; choose one of {list(KINDS)}")
    if "train_tasks" in hp:
        positive_int("train_tasks", hp["train_tasks"])
    if (hp["n_envs"] * hp["window"]) % hp["critic_batches"]:
        raise ValueError(f"critic_batches ({hp['critic_batches']!r}) must divide n_envs x window "
                         f"({hp['n_envs']} x {hp['window']})")


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
