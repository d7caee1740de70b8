"""Hyperparameter presets per algorithm and env id, in the spirit of rl-zoo's YAML files.

Each preset holds the keyword arguments of the SB3 algorithm plus four keys of
our own: ``n_envs`` (copies of the env), ``policy``, ``normalize``
(``VecNormalize`` keywords, or None for no normalization) and ``reward_type``
(the training env's reward, one of the env's ``REWARD_TYPES``; success and the
tasks do not depend on it, and evaluation only counts success and errors).  Override any key
with ``--hp key=value`` on the command line (the value is a Python literal).
"""
from __future__ import annotations

import ast
import copy
import importlib
import inspect

from logpush_env.registration import ENV_IDS

# the classes' names in SB3 and in sb3-contrib (the ``contrib`` extra), imported when asked
# for: reading the presets or the names costs no torch
CORE_ALGORITHMS = {"ppo": "PPO", "sac": "SAC"}
CONTRIB_ALGORITHMS = {"tqc": "TQC", "crossq": "CrossQ"}
ALGORITHMS = tuple(CORE_ALGORITHMS) + tuple(CONTRIB_ALGORITHMS)
OWN_KEYS = ("n_envs", "policy", "normalize", "reward_type")

# PPO, chosen on the box preset (progress reward, seed 0, validation success at rho 1e-4):
# 64 x 64 steps per update, batch 1024, lr 3e-4 reached 9% after 1M steps (with lr 1e-3 and
# log_std_init 0: 8%); 64 x 128 steps, batch 2048, lr 5e-4 reached 98% at 1.05M and 100% at
# 1.2M, at 19.0k instead of 10.0k steps/s (half the gradient steps per env step).  With seed 1
# it took off later: 70% at 3M.  The dense reward reached 0% on every preset (a local
# optimum: the pusher parks away from the block).  Batch 512 instead of 2048 (16 instead of
# 4 minibatches per epoch, so 4x the gradient steps per env step, at ~0.6x the env steps/s):
# seed 1 reached 86% at 600k (batch 2048: 0% at 1M, 24% at 2M), seeds 2 and 3 100% at 500k
# (batch 2048 at 2M: 17% and 47%); batch 256 was slower than 512 on seed 1 (16% at 500k).
_PPO = dict(
    policy="MlpPolicy",
    n_envs=64,
    reward_type="progress",
    normalize=dict(norm_obs=True, norm_reward=True, gamma=0.99),
    n_steps=128,  # 64 x 128 = 8192 steps per update, 16 minibatches x 10 epochs
    batch_size=512,
    n_epochs=10,
    learning_rate=5e-4,
    gamma=0.99,
    gae_lambda=0.95,
    clip_range=0.2,
    ent_coef=0.0,
    policy_kwargs=dict(net_arch=[64, 64], log_std_init=-0.5),
)
# Push-T with rotation: the same with 256x256 networks.  With 64x64, 5 seeds x 3M steps
# reached 0.47, 0.11, 0.00, 0.28, 0.05 test success (validation 0.03 and 0.00 at 3M for seeds 1
# and 2); with 256x256 seed 1 had 0.59 and seed 2 0.75 on validation at 3M and 2.5M, and the
# 5-seed sweep 0.40-0.65 test success (models/README.md).  The cost: 3.2-4.0k steps/s beside two
# other trainings; on the idle machine PPO's updates took 10.1 s of 11.4 s per 49k steps
# (box's 64x64: 3.1 of 3.9; benchmarks/train_throughput.py).
_PPO_PUSHT = dict(_PPO, policy_kwargs=dict(_PPO["policy_kwargs"], net_arch=[256, 256]))
# SAC on the batched env, box preset, seed 0, validation success at rho 1e-4; steps/s on the
# 2-core machine while it was shared (load average 6-10), torch on 1 thread.  The cost is
# the gradient steps (one update of the 128x128 nets on 1024 samples: tens of ms there), so
# the copies per gradient step set the rate:
# - 8 copies, 2 updates per step of all copies, batch 256, 128x128: ~375 steps/s (unshared);
#   60k steps: 10% test success.
# - 64 copies, 8 updates per step (1 per 8 env steps), batch 256, 256x256: 280-400 steps/s,
#   0% at 50k; batch 512, 64x64: ~300 steps/s, 3% at 100k (both stopped there).
# - 128 copies, 2 updates per step (1 per 64 env steps), batch 1024, 128x128:
#   576 steps/s over 1M steps (1736 s); validation 0% up to 500k, 8% at 700k, 23% at 800k,
#   22% at 1M, still rising (the stochastic rollouts succeeded in 77% of episodes near 1M).
# - this preset, 128 copies, 8 updates per step of all copies (1 per 16 env steps), batch 256,
#   64x64: 4x the updates at about the same cost per env step (one update on 256 samples of
#   the smaller nets is ~1/8 of the work); seed 0: 14% at 400k, 25% at 450k (coverage 0.73),
#   where the 128x128 preset above had 0% (coverage 0.15) at 500k.
# Each sample is used 256 * 8 / 128 = 16 times, like PPO's 10 epochs.
_SAC = dict(
    policy="MlpPolicy",
    n_envs=128,
    reward_type="progress",
    normalize=dict(norm_obs=True, norm_reward=False),
    learning_rate=1e-3,
    buffer_size=1_000_000,
    learning_starts=10_000,
    batch_size=256,
    tau=0.02,
    gamma=0.98,
    train_freq=1,
    gradient_steps=8,  # per step of all copies: 8 updates per 128 env steps
    policy_kwargs=dict(net_arch=[64, 64]),
)

# TQC (Kuznetsov et al., 2020: 2 critics of 25 quantiles, the top 2 of each dropped) and
# CrossQ (Bhatt et al., ICLR 2024: batch-normalised critics, no target network, the actor
# updated every 3rd step) on SAC's budget of updates.  Not the papers' widths: one update of
# batch 256 on this 2-core machine (one torch thread, beside other trainings) ran 33 times a
# second for SAC 256x256, 22 for TQC 256x256, 26 for CrossQ 256x256 and 5 for CrossQ with
# sb3-contrib's 1024x1024 critic (benchmarks/offpolicy_updates.py, docs/rl.md), so their
# update-to-data ratio of 1 would cost 8-59 hours of updates per 1M env steps here.
_TQC = dict(_SAC, top_quantiles_to_drop_per_net=2)
_CROSSQ = dict({key: value for key, value in _SAC.items() if key != "tau"},  # no target network
               policy_kwargs=dict(net_arch=dict(pi=[64, 64], qf=[256, 256])))

PRESETS = {
    "ppo": {**{env_id: _PPO for env_id in ENV_IDS}, "logpush_env/PushT-v0": _PPO_PUSHT},
    "sac": {env_id: _SAC for env_id in ENV_IDS},
    "tqc": {env_id: _TQC for env_id in ENV_IDS},
    "crossq": {env_id: _CROSSQ for env_id in ENV_IDS},
}

# Other observation types: the policy that reads them and what changes with it.  Pixels
# (96x96x3 uint8, channel-last; SB3 transposes them and scales them to [0, 1] itself) get no
# observation normalization, and fewer steps per update and a smaller replay buffer, because
# SB3 stores observations as float32 (PPO: 32 x 64 frames = 0.23 GB per rollout).
# its extractor, agents/rl/pixel_encoder.py's PixelFeatures, put in place by hyperparams()
_PIXEL_POLICY = dict(features_extractor_class="PixelFeatures", net_arch=[64, 64])
_OFF_POLICY_PIXELS = dict(policy="CnnPolicy", buffer_size=50_000, normalize=None, policy_kwargs=_PIXEL_POLICY)
OBSERVATION_PRESETS = {  # CrossQ has no policy but the MLP: absent from the other types
    "state": {algo: {} for algo in ALGORITHMS},
    "environment_state_agent_pos": {algo: dict(policy="MultiInputPolicy") for algo in ("ppo", "sac", "tqc")},
    "pixels": {
        "ppo": dict(policy="CnnPolicy", n_envs=32, n_steps=64, batch_size=512, n_epochs=4,
                    normalize=dict(norm_obs=False, norm_reward=True, gamma=0.99),
                    policy_kwargs=dict(_PIXEL_POLICY, log_std_init=-0.5)),
        "sac": _OFF_POLICY_PIXELS,
        "tqc": _OFF_POLICY_PIXELS,
    },
}


def check_algo(algo: str) -> str:
    """``algo`` lower-cased, or a ValueError naming it."""
    name = str(algo).lower()
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {sorted(ALGORITHMS)}")
    return name


def algorithm_class(algo: str):
    """The SB3 (or sb3-contrib) class of ``algo``; a ValueError says how to install sb3-contrib."""
    name = check_algo(algo)
    if name in CORE_ALGORITHMS:
        return getattr(importlib.import_module("stable_baselines3"), CORE_ALGORITHMS[name])
    try:
        contrib = importlib.import_module("sb3_contrib")
    except ImportError as error:
        raise ValueError(f"algorithm {name!r} needs sb3-contrib, which cannot be imported here ({error}); "
                         "install it with `pip install -e \".[contrib]\"`") from error
    return getattr(contrib, CONTRIB_ALGORITHMS[name])


def parse_overrides(items) -> dict:
    """``["key=value", ...]`` (values as Python literals, else strings) to a dict."""
    out = {}
    for item in items or ():
        key, sep, text = str(item).partition("=")
        if not sep or not key.strip():
            raise ValueError(f"a hyperparameter override must look like key=value, got {item!r}")
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            value = text
        out[key.strip()] = value
    return out


def check_obs_type(obs_type: str) -> str:
    """``obs_type`` if it is one of the env's observation types, else a ValueError naming it."""
    if obs_type not in OBSERVATION_PRESETS:  # the env's gym_pixels: no SB3 preset (its pusher reader is LogPush's)
        raise ValueError(f"unknown obs_type {obs_type!r} for SB3; choose one of {tuple(OBSERVATION_PRESETS)}")
    return obs_type


def hyperparams(algo: str, env_id: str, overrides: dict | None = None, obs_type: str = "state") -> dict:
    """The preset of (algo, env id), changed for ``obs_type`` (``OBSERVATION_PRESETS``),
    with ``overrides`` applied; unknown keys raise a ValueError."""
    algo = check_algo(algo)
    if env_id not in PRESETS[algo]:
        raise ValueError(f"no {algo} preset for env id {env_id!r}; known: {sorted(PRESETS[algo])}")
    by_algo = OBSERVATION_PRESETS[check_obs_type(obs_type)]
    if algo not in by_algo:
        raise ValueError(f"{algo} has no policy for obs_type {obs_type!r}; choose one of "
                         f"{[t for t in OBSERVATION_PRESETS if algo in OBSERVATION_PRESETS[t]]}")
    params = copy.deepcopy({**PRESETS[algo][env_id], **by_algo[algo]})
    allowed = set(inspect.signature(algorithm_class(algo)).parameters) - {"env", "self"} | set(OWN_KEYS)
    for key in overrides or {}:
        if key not in allowed:
            raise ValueError(f"unknown {algo} hyperparameter {key!r}; known: {sorted(allowed)}")
    params.update(copy.deepcopy(overrides or {}))
    kwargs = params.get("policy_kwargs") or {}
    if kwargs.get("features_extractor_class") == "PixelFeatures":
        from .pixel_encoder import PixelFeatures

        kwargs["features_extractor_class"] = PixelFeatures
    return params
