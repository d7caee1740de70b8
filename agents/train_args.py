"""Checks of the training arguments that the JAX learners (first-order, compiled model-free)
share; each raises a ValueError naming the bad value."""
from __future__ import annotations

import numpy as np

from logpush_env.env import check_rho
from logpush_env.params import preset as preset_params
from logpush_env.randomisation import check_ranges

from .evaluation.suites import preset_of
from .seed_sweep import positive_int


def check_run(env_id: str, timesteps, n_envs, seed, obs_type: str, overrides, learners: str) -> tuple:
    """(preset name, timesteps, overrides with ``n_envs`` as a key) of a state-observing learner
    (``learners`` names them in the error)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    preset = preset_of(env_id)
    if obs_type != "state":
        raise ValueError(f"{learners} observe the state only, got obs_type={obs_type!r}")
    timesteps = positive_int("timesteps", timesteps)
    overrides = dict(overrides or {})
    if n_envs is not None:
        overrides["n_envs"] = positive_int("n_envs", n_envs)
    return preset, timesteps, overrides


def checked_randomise(preset: str, key: str, ranges):
    """The randomised parameters ``ranges`` ({name: (low, high)}, the hyperparameter ``key``) as
    {name: [low, high]}, checked against ``preset``'s model; None stays None."""
    if not ranges:
        return ranges
    if "rho" in ranges:
        raise ValueError(f"{key}: rho follows the training schedule (--rho, --rho-start), it cannot be drawn")
    return {name: [low, high] for name, (low, high) in check_ranges(preset_params(preset), ranges).items()}


def target_rho(preset: str, rho) -> float:
    """``rho`` checked (N m), or the preset's where None."""
    return check_rho(rho) if rho is not None else preset_params(preset).rho
