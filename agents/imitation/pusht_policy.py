"""Diffusion Policy trained on a push-T zarr in Diffusion Policy's own layout
(``pusht_zarr``) and acting in plain gym-pusht, as the field's push-T policies do.

``train_pusht_diffusion(dataset, out)`` fits the same denoiser as ``diffusion`` (a
``ConditionalUnet1D``, DDPM's noise-prediction loss, AdamW with warm-up and cosine decay, an
EMA of the weights) to the next ``horizon`` absolute targets (px) given the last
``n_obs_steps`` low-dimensional observations of Diffusion Policy's push-T keypoint task:
the block's 9 keypoints and the agent's position (20 numbers, px), both min-max normalised.

``PushTDiffusionPolicy.act(obs)`` reads gym-pusht's own ``state`` observation (agent x, y,
block x, y, angle), places the keypoints from it and returns gym-pusht's absolute target
(px); ``evaluate_plain`` runs it in ``gym.make("gym_pusht/PushT-v0")`` with nothing between
the two, and reports LeRobot's ``pc_success`` and ``avg_max_reward``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from ..evaluation.runs import RUN_FILE, stored_path
from .diffusion import MinMax, check_settings, edge_padded, history_index, network, sample, schedulers, train_epoch
from .pusht_zarr import block_keypoints, read_pusht_zarr

ALGO = "diffusion_pusht"
MODEL_FILE = "model.pt"
PLAIN_ID = "gym_pusht/PushT-v0"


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
    def load(cls, model_dir, seed: int = 0) -> "PushTDiffusionPolicy":
        run = json.loads((Path(model_dir) / RUN_FILE).read_text())
        if run.get("algo") != ALGO:
            raise ValueError(f"{str(model_dir)!r} holds no push-T zarr diffusion policy (algo {run.get('algo')!r})")
        model = network(check_settings(run["settings"]), len(run["obs_norm"]["low"]))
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


def evaluate_plain(model_dir, episodes: int = 500, first_seed: int = 0, max_steps: int = 300, out=None,
                   progress: bool = True, batch: int = 50) -> dict:
    """The policy in plain ``gym.make("gym_pusht/PushT-v0", obs_type="state")`` on seeds
    ``first_seed, ...``, ``batch`` episodes in lockstep (one denoising pass for all): LeRobot's
    ``pc_success`` and ``avg_max_reward`` (``episodes.csv`` in ``out``)."""
    import gymnasium as gym
    import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
    from tqdm import tqdm

    from ..evaluation.episodes import EPISODE_KEYS, check_counts, world_summary
    from ..evaluation.evaluate import write_csv

    check_counts(episodes, batch, first_seed)
    policy = PushTDiffusionPolicy.load(model_dir)
    seeds = list(range(int(first_seed), int(first_seed) + int(episodes)))
    envs = [gym.make(PLAIN_ID, obs_type="state", max_episode_steps=max_steps) for _ in range(min(batch, len(seeds)))]
    rows, start = [], time.perf_counter()
    bar = tqdm(total=len(seeds), desc="gym-pusht", unit="episode", disable=not progress)
    for k in range(0, len(seeds), len(envs)):
        chunk = seeds[k : k + len(envs)]
        obs = np.array([env.reset(seed=seed)[0] for env, seed in zip(envs, chunk)])
        policy.reset()
        live = np.ones(len(chunk), bool)
        best, success_at, steps, info = np.zeros(len(chunk)), [None] * len(chunk), np.zeros(len(chunk), int), \
            [None] * len(chunk)
        for t in range(1, max_steps + 1):
            actions = policy.act(obs)
            for i in np.flatnonzero(live):
                obs[i], _, terminated, truncated, info[i] = envs[i].step(actions[i])
                best[i], steps[i] = max(best[i], float(info[i]["coverage"])), t
                if info[i]["is_success"] and success_at[i] is None:
                    success_at[i] = t
                live[i] = not (terminated or truncated)
            if not live.any():
                break
        rows += [{"seed": seed, "success": bool(info[i]["is_success"]), "steps_to_success": success_at[i],
                  "steps": int(steps[i]), "final_coverage": float(info[i]["coverage"]), "final_pos_error_m": None,
                  "final_angle_error_rad": None, "max_coverage": float(best[i]), "compute_s": None}
                 for i, seed in enumerate(chunk)]
        bar.update(len(chunk))
    bar.close()
    for env in envs:
        env.close()
    out = Path(out) if out is not None else Path("logpush_out/eval") / Path(model_dir).resolve().name / "gym-pusht"
    path = write_csv(rows, out / "episodes.csv", EPISODE_KEYS)
    summary = {"model": stored_path(model_dir), "world": "gym-pusht (plain)", "first_seed": int(first_seed),
               "batch": len(envs), **world_summary(rows), "wall_time_s": time.perf_counter() - start,
               "csv": stored_path(path)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
