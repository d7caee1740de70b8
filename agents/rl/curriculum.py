"""``RhoCurriculumCallback``: SB3's runs follow the rho curriculum (``agents.rho_curriculum``)
on every copy of the training env."""
from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback

from ..rho_curriculum import RhoCurriculum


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
