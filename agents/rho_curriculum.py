"""The rho curriculum: the learners' analogue of the planner's rho continuation.

rho falls geometrically (linearly in log rho) from ``start`` to ``end`` over the first
``fraction`` of training, then stays at ``end`` (the env's rho, at which the agent is
evaluated).  SB3's runs apply it through ``agents.rl.curriculum``, SHAC's and APG's in their
iteration loop; this module imports neither SB3 nor torch.
"""
from __future__ import annotations

import math

from logpush_env.env import check_rho


class RhoCurriculum:
    """rho (N m) as a function of training progress in [0, 1]."""

    def __init__(self, start, end, fraction: float = 0.5):
        self.start, self.end = check_rho(start), check_rho(end)
        if not self.start > self.end:
            raise ValueError(f"the curriculum must lower rho: start {start!r} must be > end {end!r}")
        if not 0 < float(fraction) <= 1:
            raise ValueError(f"curriculum fraction must be in (0, 1], got {fraction!r}")
        self.fraction = float(fraction)

    def __call__(self, progress: float) -> float:
        t = min(max(progress / self.fraction, 0.0), 1.0)
        return math.exp((1 - t) * math.log(self.start) + t * math.log(self.end))

    def as_dict(self) -> dict:
        return {"start": self.start, "end": self.end, "fraction": self.fraction}
