"""A trained SB3 model as a controller: ``act(obs) -> action`` and ``reset()``, the
interface of the planner's MPC controller, so one evaluation loop runs both."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecNormalize

from ..evaluation.runs import read_run
from .hyperparams import algorithm_class
from .vec_env import LogPushSB3VecEnv

MODEL_FILE = "model.zip"
NORMALIZER_FILE = "vecnormalize.pkl"


class SB3Agent:
    """Deterministic actions of an SB3 model on raw env observations.

    ``act`` takes one observation (n_obs,) or a batch (N, n_obs) (pixels: (N, 96, 96, 3)
    uint8; ``environment_state_agent_pos``: a dict of such arrays) and returns actions (2,)
    or (N, 2) in [-1, 1]; observations are normalized with the training run's
    ``VecNormalize`` statistics when there are any.
    ``batched = True`` tells the evaluation loop that it may pass a batch.
    """

    batched = True

    def __init__(self, model, normalizer: VecNormalize | None = None, env_id: str | None = None, rho=None,
                 obs_type: str = "state"):
        self.model, self.normalizer = model, normalizer
        self.env_id, self.rho, self.obs_type = env_id, rho, obs_type

    @classmethod
    def load(cls, model_dir, model_file: str = MODEL_FILE, normalizer_file: str = NORMALIZER_FILE,
             torch_threads: int | None = 1) -> "SB3Agent":
        """The agent saved by ``logpush train`` in ``model_dir`` (its model, normalizer and run.json).
        ``torch_threads`` sets torch's (process-wide) thread count unless None: one observation
        per call runs fastest on one thread (here 3 ms per step against 11 ms with two threads
        on two busy cores, for the 256x256 push-T policy)."""
        model_dir = Path(model_dir)
        run = read_run(model_dir)
        algo = algorithm_class(run["algo"])
        if torch_threads is not None:
            torch.set_num_threads(int(torch_threads))
        model = algo.load(model_dir / model_file, device="cpu")
        obs_type = run.get("obs_type", "state")  # runs written before observation types were state runs
        normalizer = None
        if (model_dir / normalizer_file).is_file():
            env = LogPushSB3VecEnv(run["env_id"], 1, obs_type=obs_type)
            normalizer = VecNormalize.load(str(model_dir / normalizer_file), env)
            normalizer.training, normalizer.norm_reward = False, False
        return cls(model, normalizer, run["env_id"], run["rho"], obs_type)

    def reset(self) -> None:
        """Start of a task (the MLP policy keeps no state)."""

    def act(self, obs) -> np.ndarray:
        if self.obs_type == "state":
            obs = np.asarray(obs, np.float32)
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=True)
        return np.clip(action, -1.0, 1.0)
