"""Resumable SB3 runs: a checkpoint after every evaluation and every ``checkpoint_freq`` env
steps, and a rerun on the same ``out`` that continues from the last one.

A checkpoint is a folder ``resume_<steps>/`` (the model, the off-policy agents' replay
buffer, the VecNormalize statistics) and then ``checkpoint.pkl`` (``agents.checkpoints``,
written atomically) that names it, with the evaluation history, the best score and the
wall time so far; older folders are removed after.  A kill leaves the last complete
checkpoint.  On resume the model continues counting from its ``num_timesteps`` to the same
total, so the rho curriculum (a function of steps) and the evaluation schedule pick up
where they were; the env copies start fresh episodes (the episodes in flight are lost).
"""
from __future__ import annotations

import shutil
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from .. import checkpoints
from .policy import MODEL_FILE, NORMALIZER_FILE

BUFFER_FILE = "replay_buffer.pkl"


def _folder(out: Path, steps: int) -> Path:
    return out / f"resume_{int(steps)}"


class ResumeCheckpoint(BaseCallback):
    """Writes the checkpoint (module docstring) at the first rollout end after each
    evaluation of ``evaluator`` and after every ``every`` env steps (None: only after
    evaluations), and at the end of training.  At a rollout's end the off-policy agents'
    buffer holds its transitions, so a resumed run has every transition of the first one."""

    def __init__(self, out, record: dict, evaluator, every: int | None, wall_before: float = 0.0):
        super().__init__()
        self.out, self.record, self.evaluator, self.every = Path(out), record, evaluator, every
        self.wall_before, self.last, self.evaluations = float(wall_before), 0, 0

    def _on_training_start(self) -> None:
        self.last, self.evaluations = self.num_timesteps, len(self.evaluator.history)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        due = self.every is not None and self.num_timesteps - self.last >= self.every
        if due or len(self.evaluator.history) > self.evaluations:
            self.save()

    def _on_training_end(self) -> None:
        self.save()

    def save(self) -> None:
        folder = _folder(self.out, self.num_timesteps)
        folder.mkdir(parents=True, exist_ok=True)
        self.model.save(folder / MODEL_FILE)
        if isinstance(self.model, OffPolicyAlgorithm):
            self.model.save_replay_buffer(folder / BUFFER_FILE)
        normalizer = self.model.get_vec_normalize_env()
        if normalizer is not None:
            normalizer.save(str(folder / NORMALIZER_FILE))
        checkpoints.save(self.out / checkpoints.CHECKPOINT_FILE, self.record, {
            "folder": folder.name, "num_timesteps": int(self.num_timesteps), "history": self.evaluator.history,
            "best": self.evaluator.best, "last_eval": self.evaluator.last_eval,
            "wall_time_s": self.wall_before + self.evaluator.elapsed()})
        for old in self.out.glob("resume_*"):
            if old != folder:
                shutil.rmtree(old, ignore_errors=True)
        self.last, self.evaluations = self.num_timesteps, len(self.evaluator.history)


def restore(out: Path, record: dict, env, algorithm, device: str = "cpu"):
    """(model, env, checkpoint) from the checkpoint in ``out`` of the run ``record``, or None
    where there is none: the model of ``algorithm`` (an SB3 class) on ``env`` (VecNormalize
    statistics loaded into it), with its replay buffer."""
    checkpoint = checkpoints.load(Path(out) / checkpoints.CHECKPOINT_FILE, record)
    if checkpoint is None:
        return None
    folder = Path(out) / checkpoint["folder"]
    if isinstance(env, VecNormalize):
        env = VecNormalize.load(str(folder / NORMALIZER_FILE), env.venv)
    model = algorithm.load(folder / MODEL_FILE, env=env, device=device)
    if isinstance(model, OffPolicyAlgorithm):
        model.load_replay_buffer(folder / BUFFER_FILE)
    return model, env, checkpoint
