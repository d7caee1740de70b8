"""The rho curriculum: the RL analogue of the planner's rho continuation.

rho falls geometrically (linearly in log rho) from ``start`` to ``end`` over the
first ``fraction`` of training, then stays at ``end`` (the env's rho, at which the
agent is evaluated).  ``RhoCurriculumCallback`` applies it to every copy of the
training env.
"""
from __future__ import annotations

import math

from stable_baselines3.common.callbacks import BaseCallback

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


class RhoCurriculumCallback(BaseCallback):
    """Sets the training env's rho from the curriculum at every step (all copies),
    and logs it as ``train/rho``."""

    def __init__(self, curriculum: RhoCurriculum, total_timesteps: int):
        super().__init__()
        self.curriculum, self.total = curriculum, int(total_timesteps)
        self.rho = None

    def _apply(self) -> None:
        rho = self.curriculum(self.num_timesteps / self.total)
        if self.rho is None or abs(rho / self.rho - 1) > 1e-3:
            self.training_env.env_method("set_rho", rho)
            self.rho = rho
        self.logger.record("train/rho", self.rho)

    def _on_training_start(self) -> None:
        self._apply()

    def _on_step(self) -> bool:
        self._apply()
        return True
