"""Domain randomisation: each copy of the batched env draws its own model parameters,
uniformly in given ranges, at every reset (Tobin et al., IROS 2017), so that a policy
trained on them does not fit one model only.

``ranges`` maps parameter names (``RANDOMISABLE``) to (low, high) in the parameter's units
(k_a N/m, inertia kg m^2, com_x and com_y m, rho N m, mu dimensionless).
"""
from __future__ import annotations

import math

import numpy as np

from .compiled import PARAM_FIELDS
from .params import ModelParams

RANDOMISABLE = ("k_a", "inertia", "com_x", "com_y", "rho", "mu")
POSITIVE = ("k_a", "inertia", "rho")


def check_ranges(params: ModelParams, ranges) -> dict:
    """``ranges`` checked against ``params``: a ValueError names an unknown parameter, a range
    that is not finite with low <= high, a non-positive bound of a positive parameter, or
    ``mu`` on a frictionless model (where it does nothing)."""
    checked = {}
    for name, bounds in dict(ranges or {}).items():
        if name not in RANDOMISABLE:
            raise ValueError(f"unknown randomised parameter {name!r}; choose from {list(RANDOMISABLE)}")
        try:
            low, high = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: a range must be (low, high), got {bounds!r}") from None
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(f"{name}: the range must be finite with low <= high, got ({low!r}, {high!r})")
        if name in POSITIVE and low <= 0:
            raise ValueError(f"{name}: the range must be > 0, got ({low!r}, {high!r})")
        if name == "mu" and (not params.friction or low < 0):
            raise ValueError(f"mu: the model {params.name!r} has no friction, or the range is negative: ({low!r}, {high!r})")
        checked[name] = (low, high)
    return checked


def draw(vector: np.ndarray, ranges: dict, rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` copies (n, len(PARAM_FIELDS)) of the parameter ``vector``, each ranged
    parameter drawn uniformly in its range."""
    out = np.repeat(np.asarray(vector, float)[None], n, axis=0)
    for name, (low, high) in ranges.items():
        out[:, PARAM_FIELDS.index(name)] = rng.uniform(low, high, n)
    return out


def parse_ranges(items) -> dict:
    """``["k_a=1200:1800", ...]`` (the command line's ``--randomise``) as {name: (low, high)}."""
    ranges = {}
    for item in items or ():
        name, sep, bounds = str(item).partition("=")
        low, colon, high = bounds.partition(":")
        if not sep or not colon:
            raise ValueError(f"--randomise takes NAME=LOW:HIGH, got {item!r}")
        try:
            ranges[name.strip()] = (float(low), float(high))
        except ValueError:
            raise ValueError(f"--randomise {item!r}: LOW and HIGH must be numbers") from None
    return ranges
