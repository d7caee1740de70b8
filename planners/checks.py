"""Validation of option values: a ValueError that names the bad value."""
from __future__ import annotations

import math

import numpy as np


def check_number(name: str, value, low: float = 0.0, strict: bool = True, allow_none: bool = False):
    """A ValueError naming ``value`` unless it is a finite number > ``low`` (>= when not
    ``strict``), or None when ``allow_none``."""
    if value is None and allow_none:
        return
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not (ok and (value > low if strict else value >= low)):
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} {low:g}{' or None' if allow_none else ''}, got {value!r}")


def check_int(name: str, value, low: int = 1):
    """A ValueError naming ``value`` unless it is an integer >= ``low``."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
