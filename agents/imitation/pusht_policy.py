"""Diffusion Policy trained on a push-T zarr in Diffusion Policy's own layout
(``pusht_zarr``) and acting in plain gym-pusht, as the field's push-T policies do.

``train_pusht_diffusion(dataset, out)`` fits the same denoiser as ``diffusion`` (a
``ConditionalUnet1D``, DDPM's noise-prediction loss, AdamW with warm-up and cosine decay, an
EMA of the weights) to the next ``horizon`` absolute targets (px) given the last
``n_obs_steps`` low-dimensional observations of Diffusion Policy's push-T keypoint task:
the block's 9 keypoints and the agent's position (20 numbers, px), both min-max normalised.

``PushTDiffusionPolicy.act(obs)`` reads gym-pusht's own ``state`` observation (agent x, y,
block x, y, angle), places the keypoints from it and returns gym-pusht's absolute target
(px); ``PushTDiffusionAgent`` is it in LogPush's units (the agent that ``agents.models``
loads), and ``logpush evaluate --world gym-pusht`` (``evaluate_plain``) runs it in
``gym.make("gym_pusht/PushT-v0")`` with nothing between the two, and reports LeRobot's
``pc_success`` and ``avg_max_reward``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from logpush_env.gym_frame import points_to_gym, points_to_logpush, pose_to_gym
from logpush_env.params import preset

from ..evaluation.runs import RUN_FILE, stored_path
from ..evaluation.stored_files import read_json
from ..evaluation.suites import preset_of
from .diffusion import MinMax, check_acting, check_settings, edge_padded, history_index, network, sample, schedulers, train_epoch
from .pusht_zarr import block_keypoints, read_pusht_zarr

ALGO = "diffusion_pusht"
MODEL_FILE = "model.pt"
GYM_ENV_ID = "logpush_env/PushTGym-v0"  # LogPush's model calibrated to gym-pusht, where the agent acts in LogPush


def features(states_px) -> np.ndarray:
    """Diffusion Policy's low-dimensional push-T observation (T, 20): the 9 block keypoints
    (px), flattened, then the agent's position (px), of gym-pusht states (T, 5)."""
    states_px = np.atleast_2d(np.asarray(states_px, np.float64))
    return np.concatenate([block_keypoints(states_px).reshape(len(states_px), -1), states_px[:, :2]], axis=1)


def chunks_of(actions, ends, horizon: int) -> tuple:
    """The next ``horizon`` actions of every step (T, H, 2), edge-padded past its episode's
    end, and the mask of the steps within it (T, H)."""
    ends = np.asarray(ends, np.int64)
    steps = np.arange(int(ends[-1]))
    stop = np.repeat(ends, np.diff(ends, prepend=0))
    index = steps[:, None] + np.arange(horizon)
    mask = index < stop[:, None]
    return edge_padded(np.asarray(actions, np.float32)[np.minimum(index, stop[:, None] - 1)], mask), mask


def train_pusht_diffusion(dataset, out, seed: int = 0, torch_threads: int = 1, progress: bool = True,
                          **settings) -> dict:
    """Fit the denoiser on the push-T zarr ``dataset`` (a ``pusht.zarr`` or the folder that
    holds one) and save it in ``out`` (``model.pt``, ``run.json``); settings: diffusion's DEFAULTS."""
    from diffusers.optimization import get_cosine_schedule_with_warmup
    from diffusers.training_utils import EMAModel
    from tqdm import tqdm

    s = check_settings(settings)
    path = Path(dataset) / "pusht.zarr" if (Path(dataset) / "pusht.zarr").exists() else Path(dataset)
    data = read_pusht_zarr(path)
    ends = data["meta/episode_ends"]
    if s["episodes"] is not None:
        ends = ends[: int(s["episodes"])]
    steps = int(ends[-1])
    obs = features(data["data/state"][:steps]).astype(np.float32)
    targets, mask = chunks_of(data["data/action"][:steps], ends, s["horizon"])
    obs_norm, chunk_norm = MinMax.fit(obs), MinMax.fit(targets)
    cond = torch.from_numpy(obs_norm(obs))[torch.from_numpy(history_index(ends, s["n_obs_steps"]))].flatten(1)
    chunks, valid = torch.from_numpy(chunk_norm(targets)), torch.from_numpy(mask[..., None])
    torch.manual_seed(int(seed))
    torch.set_num_threads(int(torch_threads))
    model = network(s, obs.shape[1])
    ddpm, _ = schedulers(s)
    steps_per_epoch = max(len(chunks) // s["batch_size"], 1)
    optimizer = torch.optim.AdamW(model.parameters(), lr=s["lr"], betas=(0.95, 0.999), weight_decay=s["weight_decay"])
    schedule = get_cosine_schedule_with_warmup(optimizer, int(s["warmup_steps"]), s["epochs"] * steps_per_epoch)
    ema = EMAModel(model.parameters(), power=s["ema_power"], use_ema_warmup=True)
    generator = torch.Generator().manual_seed(int(seed))
    start, losses = time.perf_counter(), []
    for _ in tqdm(range(s["epochs"]), desc="diffusion (push-T zarr)", unit="epoch", disable=not progress):
        losses.append(train_epoch(model, ddpm, chunks, lambda rows, generator=None: cond[rows], valid, optimizer,
                                  schedule, ema, generator, s["batch_size"], steps_per_epoch))
    ema.copy_to(model.parameters())
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.save(model.state_dict(), out / MODEL_FILE)
    summary = {"algo": ALGO, "dataset": stored_path(path), "episodes": int(len(ends)), "samples": steps,
               "settings": {**s, "down_dims": list(s["down_dims"])}, "seed": int(seed),
               "obs_norm": obs_norm.to_json(), "chunk_norm": chunk_norm.to_json(), "epoch_losses": losses,
               "gradient_steps": s["epochs"] * steps_per_epoch, "wall_time_s": time.perf_counter() - start,
               "torch_threads": int(torch_threads), "observation": "9 block keypoints + agent position (px)",
               "action": "absolute target (px)"}
    (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
    return summary


class PushTDiffusionPolicy:
    """A trained push-T diffusion policy in gym-pusht's units: ``act(obs)`` on gym-pusht's
    ``state`` observations (B, 5) or (5,) -> absolute targets (B, 2) or (2,) px.  It keeps
    each episode's last ``n_obs_steps`` observations and its chunk, whose first ``execute``
    entries it plays before sampling again (all episodes at once); ``reset()`` starts the
    episodes (and the noise stream from ``seed``)."""

    def __init__(self, model, run: dict, seed: int = 0):
        self.model, self.s, self.seed = model.eval(), check_settings(run["settings"]), int(seed)
        self.obs_norm, self.chunk_norm = MinMax(**run["obs_norm"]), MinMax(**run["chunk_norm"])
        self.ddim = schedulers(self.s)[1]
        self.generator = torch.Generator()
        self.reset()

    @classmethod
    def load(cls, model_dir, seed: int = 0, **acting) -> "PushTDiffusionPolicy":
        """The policy saved in ``model_dir``; ``acting`` (``execute``, ``inference_steps``)
        replaces the trained settings for acting."""
        run = read_json(Path(model_dir) / RUN_FILE)
        if run.get("algo") != ALGO:
            raise ValueError(f"{str(model_dir)!r} holds no push-T zarr diffusion policy (algo {run.get('algo')!r})")
        check_acting(acting)
        run = {**run, "settings": check_settings({**run["settings"], **acting})}
        model = network(run["settings"], len(run["obs_norm"]["low"]))
        model.load_state_dict(torch.load(Path(model_dir) / MODEL_FILE, weights_only=True))
        return cls(model, run, seed)

    def reset(self) -> None:
        self.generator.manual_seed(self.seed)
        self._history, self._chunk, self._index = None, None, self.s["execute"]

    def act(self, obs) -> np.ndarray:
        obs = np.asarray(obs, np.float64)
        x = features(obs).astype(np.float32)[:, None]  # (B, 1, 20)
        self._history = np.repeat(x, self.s["n_obs_steps"], 1) if self._history is None else \
            np.concatenate([self._history[:, 1:], x], axis=1)
        if self._index >= self.s["execute"]:
            cond = torch.from_numpy(self.obs_norm(self._history)).reshape(len(x), -1)
            self._chunk = self.chunk_norm.inverse(sample(self.model, self.ddim, cond, self.s["horizon"],
                                                         self.generator).numpy())
            self._index = 0
        action = self._chunk[:, self._index].astype(np.float64)
        self._index += 1
        return action[0] if obs.ndim == 1 else action


class PushTDiffusionAgent:
    """The policy as an agent of ``agents.models``: ``act(obs)`` on LogPush ``pusht_gym``'s
    state observations (6,) or (N, 6), m, maps them to gym-pusht's state (px), and its target
    back to the move onto it, clipped to [-1, 1] (LogPush's pusher lands where it is sent).
    ``gym_policy`` is the policy itself, which ``--world gym-pusht`` runs in plain gym-pusht."""

    batched = True
    obs_type = "state"
    env_id = GYM_ENV_ID

    def __init__(self, policy: PushTDiffusionPolicy):
        self.gym_policy, self.params = policy, preset(preset_of(GYM_ENV_ID))
        self.rho = float(self.params.rho)

    @classmethod
    def load(cls, model_dir, **acting) -> "PushTDiffusionAgent":
        return cls(PushTDiffusionPolicy.load(model_dir, **acting))

    def reset(self) -> None:
        self.gym_policy.reset()

    def act(self, obs) -> np.ndarray:
        obs = np.asarray(obs, np.float64)
        batch = np.atleast_2d(obs)
        if batch.shape[1:] != (6,) or obs.ndim > 2:
            raise ValueError(f"state observation must have shape (6,) or (N, 6), got shape {obs.shape}")
        poses = [pose_to_gym((x, y, np.arctan2(s, c))) for x, y, c, s in batch[:, 2:]]
        states_px = np.concatenate([points_to_gym(batch[:, :2]), np.reshape(poses, (-1, 3))], axis=1)
        target = points_to_logpush(self.gym_policy.act(states_px))
        action = np.clip((target - batch[:, :2]) / self.params.u_max, -1.0, 1.0)
        return action if obs.ndim == 2 else action[0]


def evaluate_plain(model_dir, episodes: int = 500, first_seed: int = 0, max_steps: int = 300, out=None,
                   progress: bool = True, batch: int = 50) -> dict:
    """The policy in plain ``gym.make("gym_pusht/PushT-v0", obs_type="state")`` on seeds
    ``first_seed, ...``, ``batch`` episodes in lockstep (one denoising pass for all): LeRobot's
    ``pc_success`` and ``avg_max_reward`` (``episodes.csv`` in ``out``), as ``logpush evaluate
    --world gym-pusht`` gives them (``evaluation.episodes.evaluate_in_world``)."""
    from ..evaluation.episodes import check_counts, evaluate_in_world

    check_counts(episodes, batch, first_seed)
    return evaluate_in_world(model_dir, PushTDiffusionAgent.load, "gym-pusht", episodes, first_seed, max_steps, out,
                             progress, batch=batch)
