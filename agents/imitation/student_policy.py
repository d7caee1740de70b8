"""A DAgger student of a stored teacher as a network and a controller (trained by
``agents.teaching.student_training``): ``StudentPolicy`` maps the env's state observations or 96 x 96 frames
(LogPush's ``pixels`` or gym-pusht-style ``gym_pixels``) to actions, ``StudentAgent`` loads
one from its run folder (``model.pt``, ``run.json``) and acts on one observation or a batch.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from logpush_env.compiled import FRAME_TYPES

from ..evaluation.runs import RUN_FILE
from .frame_augment import FrameAugment
from .frame_encoder import FrameEncoder

MODEL_FILE = "model.pt"
OBS_TYPES = ("state",) + FRAME_TYPES


def check_obs_type(obs_type: str) -> str:
    if obs_type not in OBS_TYPES:
        raise ValueError(f"unknown obs_type {obs_type!r} for a DAgger student; choose one of {list(OBS_TYPES)}")
    return obs_type


class StudentPolicy(torch.nn.Module):
    """Observations (N, n_obs) float32 or frames (N, 96, 96, 3) uint8 of ``obs_type`` -> actions
    (N, 2) in [-1, 1] (the pusher's position is read from frames in image coordinates; frames
    are augmented by ``augment`` in training, that is when ``forward`` gets a generator)."""

    def __init__(self, obs_type: str, n_obs: int, hidden, channels: int, shift: int,
                 augment: FrameAugment = FrameAugment()):
        super().__init__()
        self.frames = obs_type in FRAME_TYPES
        if self.frames:
            self.encoder = FrameEncoder(1.0, channels, shift, style=obs_type, augment=augment)
            width = self.encoder.features
        else:
            self.register_buffer("mean", torch.zeros(n_obs))
            self.register_buffer("std", torch.ones(n_obs))
            width = n_obs
        layers = []
        for size in hidden:
            layers += [torch.nn.Linear(width, size), torch.nn.ReLU()]
            width = size
        self.head = torch.nn.Sequential(*layers, torch.nn.Linear(width, 2))

    def forward(self, obs, generator=None):
        x = self.encoder(obs, generator) if self.frames else (obs - self.mean) / self.std
        return torch.tanh(self.head(x))


class StudentAgent:
    """A trained student as a batched controller: ``act(obs)`` on one observation or a batch."""

    batched = True

    def __init__(self, policy: StudentPolicy, obs_type: str, env_id: str, rho: float):
        self.policy, self.obs_type, self.env_id, self.rho = policy.eval(), obs_type, env_id, rho

    @classmethod
    def load(cls, model_dir) -> "StudentAgent":
        model_dir = Path(model_dir)
        run = read_run(model_dir)
        s = run["settings"]
        policy = StudentPolicy(run["obs_type"], run["n_obs"], s["hidden"], s["channels"], s["shift"])
        policy.load_state_dict(torch.load(model_dir / MODEL_FILE, weights_only=True))
        return cls(policy, run["obs_type"], run["env_id"], run["rho"])

    def reset(self) -> None:
        """Start of a task (the student keeps no state)."""

    def act(self, obs) -> np.ndarray:
        frames = self.obs_type in FRAME_TYPES
        obs = np.asarray(obs, np.uint8 if frames else np.float32)
        single = obs.ndim == (3 if frames else 1)
        with torch.no_grad():
            action = self.policy(torch.from_numpy(np.ascontiguousarray(obs[None] if single else obs))).numpy()
        return action[0].astype(np.float64) if single else action.astype(np.float64)


def read_run(model_dir) -> dict:
    """The run.json of a student in ``model_dir``; a ValueError where there is none."""
    path = Path(model_dir) / RUN_FILE
    if not path.is_file():
        raise ValueError(f"no {RUN_FILE} in model directory {str(model_dir)!r}: not a `logpush train --algo dagger` output")
    run = json.loads(path.read_text())
    if run.get("algo") != "dagger":
        raise ValueError(f"{str(path)!r} is a run of {run.get('algo')!r}, not a DAgger student")
    return run
