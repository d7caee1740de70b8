"""The rho continuation schedule: validation, rounds, and the sigma warm start between rounds."""
from __future__ import annotations

import math
from typing import Tuple

import numpy as np


def check_schedule(schedule) -> Tuple[float, ...]:
    """``schedule`` as a tuple of floats, or a ValueError naming the bad value."""
    try:
        values = tuple(float(r) for r in schedule)
    except (TypeError, ValueError):
        raise ValueError(f"schedule must be a sequence of numbers, got {schedule!r}") from None
    if not values:
        raise ValueError(f"schedule must not be empty, got {schedule!r}")
    for r in values:
        if not (math.isfinite(r) and r > 0):
            raise ValueError(f"schedule values must be finite and > 0, got {r!r} in {schedule!r}")
    for a, b in zip(values, values[1:]):
        if not b < a:
            raise ValueError(f"schedule must be strictly decreasing, got {b!r} after {a!r} in {schedule!r}")
    return values


def rounds(schedule: Tuple[float, ...], env_rho: float) -> Tuple[float, ...]:
    """The rho of each round: ``schedule`` down to the env's rho (appended when the
    schedule ends above it; values below it are dropped)."""
    kept = tuple(r for r in schedule if r > env_rho * (1 + 1e-12))
    return kept + (env_rho,)


def shift_sigma(sigma, rho_prev: float, rho: float):
    """Warm start of sigma for a round at ``rho`` from one at ``rho_prev``: open gaps
    (sigma > 0, s > lambda) keep s, active contacts keep lambda."""
    delta = 0.5 * math.log(rho_prev / rho)
    return sigma + np.where(sigma > 0, delta, -delta)
