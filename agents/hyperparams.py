"""Hyperparameter presets per algorithm and env id, in the spirit of rl-zoo's YAML files.

Each preset holds the keyword arguments of the SB3 algorithm plus three keys of
our own: ``n_envs`` (copies of the env), ``policy`` and ``normalize``
(``VecNormalize`` keywords, or None for no normalization).  Override any key
with ``--hp key=value`` on the command line (the value is a Python literal).
"""
from __future__ import annotations

import ast
import copy
import inspect

from stable_baselines3 import PPO, SAC

from logpush_env.registration import ENV_IDS

ALGORITHMS = {"ppo": PPO, "sac": SAC}
OWN_KEYS = ("n_envs", "policy", "normalize")

_PPO = dict(
    policy="MlpPolicy",
    n_envs=64,
    normalize=dict(norm_obs=True, norm_reward=True, gamma=0.99),
    n_steps=64,  # 64 x 64 = 4096 steps per update
    batch_size=1024,
    n_epochs=10,
    learning_rate=3e-4,
    gamma=0.99,
    gae_lambda=0.95,
    clip_range=0.2,
    ent_coef=0.0,
    policy_kwargs=dict(net_arch=[64, 64], log_std_init=-0.5),
)
_SAC = dict(
    policy="MlpPolicy",
    n_envs=8,
    normalize=dict(norm_obs=True, norm_reward=False),
    learning_rate=1e-3,
    buffer_size=300_000,
    learning_starts=2_000,
    batch_size=256,
    tau=0.02,
    gamma=0.98,
    train_freq=1,
    gradient_steps=2,  # per step of all copies: 2 updates per 8 env steps
    policy_kwargs=dict(net_arch=[128, 128]),
)

PRESETS = {
    "ppo": {
        "logpush_env/PushBox-v0": _PPO,
        "logpush_env/PushTNoRot-v0": _PPO,
        "logpush_env/PushT-v0": dict(_PPO, n_steps=128),
    },
    "sac": {env_id: _SAC for env_id in ENV_IDS},
}


def check_algo(algo: str) -> str:
    """``algo`` lower-cased, or a ValueError naming it."""
    name = str(algo).lower()
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {sorted(ALGORITHMS)}")
    return name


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


def hyperparams(algo: str, env_id: str, overrides: dict | None = None) -> dict:
    """The preset of (algo, env id) with ``overrides`` applied; unknown keys raise a ValueError."""
    algo = check_algo(algo)
    if env_id not in PRESETS[algo]:
        raise ValueError(f"no {algo} preset for env id {env_id!r}; known: {sorted(PRESETS[algo])}")
    params = copy.deepcopy(PRESETS[algo][env_id])
    allowed = set(inspect.signature(ALGORITHMS[algo]).parameters) - {"env", "self"} | set(OWN_KEYS)
    for key in overrides or {}:
        if key not in allowed:
            raise ValueError(f"unknown {algo} hyperparameter {key!r}; known: {sorted(allowed)}")
    params.update(copy.deepcopy(overrides or {}))
    return params
