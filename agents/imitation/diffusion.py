"""Diffusion Policy (Chi et al., RSS 2023) on planner demonstrations, state or pixel observations.

``train_diffusion(dataset, out)`` fits ``unet.ConditionalUnet1D`` to denoise the next
``horizon`` chunk entries given the last ``n_obs_steps`` observations (the FiLM condition:
state observations, or the features of frames by ``frame_encoder.FrameEncoder``, trained
with the U-Net), by DDPM's noise-prediction loss (``diffusers``' DDPMScheduler,
squared-cosine betas, ``train_steps`` diffusion steps).  A chunk entry (``predict``) is the
commanded pusher position over the workspace half width (``target``, as in
``agents.imitation.bc``), that position less the pusher's at the chunk's start
(``relative``, the default), or the env action (``action``).  State observations and chunk
entries are min-max normalised to [-1, 1] per dimension (as the paper; frames are divided by
255); ``relative`` entries per dimension and chunk step, so that the first steps, which move
the pusher at most ``u_max`` from where it is, are resolved as finely as the whole chunk
(the network's errors are about the same at every step in normalised units).  Training:
AdamW with a linear warm-up and a cosine decay, an EMA of the weights (diffusers' EMAModel,
the paper's power 0.75) which is what is saved.  Chunk steps past an episode's end repeat
its last entry and observations before its start repeat its first (the paper's padding), but
the loss leaves the padded chunk steps out, as BC's does: every demonstration ends on
reaching the goal, so padding taught the policy to stand still wherever it was near it.
Here the chunk starts at the current step (the paper's starts at the oldest observed one and
drops the entries before the current step).

``DiffusionAgent`` samples a chunk with DDIM (``inference_steps`` steps, deterministic
given the initial noise, which a seeded torch generator draws), executes its first
``execute`` entries in order (default 2, chosen on the validation suites; the paper's 8),
then samples again; it keeps each env's observation history and place in its chunk.

``out`` receives ``model.pt`` (the EMA weights) and ``run.json`` (algo "diffusion",
settings, normalisation, the dataset's name, the loss per epoch, the training time), and
after every epoch ``checkpoint.pkl`` (``agents.checkpoints``: the network, the EMA, AdamW's
and the schedule's states, the random generator, the epoch): the same call rerun on the
same ``out`` resumes after the last finished epoch and ends with the same weights, to the
bit, as a run never stopped.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from .. import checkpoints
from ..evaluation.runs import RUN_FILE, saved_algo, stored_path
from ..rl.pixel_encoder import pusher_from_frames
from .bc import (
    MODEL_FILE,
    PREDICT,
    command_action,
    dataset_record,
    masked_mse,
    demo_samples,
    read_run,
    save_model,
)
from .datasets import IMAGE_SIZE
from .frame_encoder import FrameEncoder
from .unet import ConditionalUnet1D

DEFAULTS = dict(n_obs_steps=2, horizon=16, execute=2, down_dims=(32, 64, 128), kernel=5, step_dim=64,
                train_steps=100, inference_steps=10, epochs=16, batch_size=64, lr=1e-3, weight_decay=1e-6,
                warmup_steps=200, ema_power=0.75, predict="relative", episodes=None)  # episodes: as BC's
PREDICTIONS = (*PREDICT, "relative")  # a chunk entry: BC's kinds, or a commanded position relative to the pusher
INTEGER_SETTINGS = ("n_obs_steps", "horizon", "execute", "kernel", "step_dim", "train_steps", "inference_steps",
                    "epochs", "batch_size")
GROUPS = 8  # GroupNorm groups: every width in down_dims is a multiple
OBS_TYPES = ("state", "pixels")  # pixels: the env's 96 x 96 frames through a FrameEncoder
EVAL_BATCH = 2048  # samples per forward pass when measuring the loss
THRESHOLD = 0.95  # coverage of success, the paper's score's scale


ACTING_SETTINGS = ("execute", "inference_steps")  # what acting may change in a trained policy


def check_acting(overrides: dict) -> None:
    """A ValueError naming any ``overrides`` key that is not an acting setting."""
    unknown = set(overrides) - set(ACTING_SETTINGS)
    if unknown:
        raise ValueError(f"only {' and '.join(ACTING_SETTINGS)} can be overridden at load, got {sorted(unknown)}")


def check_settings(settings: dict) -> dict:
    """DEFAULTS updated by ``settings``; a ValueError names a bad or unknown one."""
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown diffusion setting(s) {sorted(unknown)}; known: {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **settings}
    for name in INTEGER_SETTINGS:
        if isinstance(s[name], bool) or not isinstance(s[name], int) or s[name] < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {s[name]!r}")
    dims = s["down_dims"]
    if not (isinstance(dims, (list, tuple)) and dims and all(isinstance(d, int) and d >= GROUPS and d % GROUPS == 0
                                                             for d in dims)):
        raise ValueError(f"down_dims must be a non-empty sequence of multiples of {GROUPS}, got {dims!r}")
    s["down_dims"] = tuple(dims)
    if s["horizon"] % 2 ** (len(dims) - 1):
        raise ValueError(f"horizon ({s['horizon']}) must be divisible by 2 ** (len(down_dims) - 1) = "
                         f"{2 ** (len(dims) - 1)}")
    if s["execute"] > s["horizon"]:
        raise ValueError(f"execute ({s['execute']}) must be at most horizon ({s['horizon']})")
    if s["inference_steps"] > s["train_steps"]:
        raise ValueError(f"inference_steps ({s['inference_steps']}) must be at most train_steps ({s['train_steps']})")
    if s["kernel"] % 2 == 0:
        raise ValueError(f"kernel must be odd (same-length convolutions), got {s['kernel']!r}")
    for name in ("lr", "weight_decay", "warmup_steps", "ema_power"):
        if isinstance(s[name], bool) or not (isinstance(s[name], (int, float)) and s[name] >= 0):
            raise ValueError(f"{name} must be a number >= 0, got {s[name]!r}")
    if s["predict"] not in PREDICTIONS:
        raise ValueError(f"predict must be one of {list(PREDICTIONS)}, got {s['predict']!r}")
    return s


def check_obs_type(obs_type: str) -> str:
    if obs_type not in OBS_TYPES:
        raise ValueError(f"unknown obs_type {obs_type!r} for diffusion policy; choose one of {list(OBS_TYPES)}")
    return obs_type


def schedulers(s: dict):
    """(DDPMScheduler for training, DDIMScheduler for acting with ``inference_steps`` set),
    both on the same squared-cosine schedule of ``train_steps`` steps, samples clipped to [-1, 1]."""
    from diffusers import DDIMScheduler, DDPMScheduler

    config = dict(num_train_timesteps=s["train_steps"], beta_schedule="squaredcos_cap_v2", clip_sample=True,
                  prediction_type="epsilon")
    ddim = DDIMScheduler(**config, set_alpha_to_one=True, steps_offset=0)
    ddim.set_timesteps(s["inference_steps"])
    return DDPMScheduler(**config), ddim


def network(s: dict, n_obs: int, obs_type: str = "state", workspace: float = 0.0) -> torch.nn.Module:
    """The denoiser of 2-d chunk entries conditioned on ``n_obs_steps`` observations: state
    observations of ``n_obs`` numbers (a ``ConditionalUnet1D``), or frames (a ModuleDict of the
    ``encoder``, a FrameEncoder over the half width ``workspace`` (m), and the ``unet``)."""
    if obs_type == "pixels":
        encoder = FrameEncoder(workspace)
        return torch.nn.ModuleDict({"encoder": encoder, "unet": network(s, encoder.features)})
    return ConditionalUnet1D(2, s["n_obs_steps"] * n_obs, s["down_dims"], s["kernel"], GROUPS, s["step_dim"])


def unet_of(model) -> ConditionalUnet1D:
    """The U-Net of a ``network``."""
    return model["unet"] if isinstance(model, torch.nn.ModuleDict) else model


def encoded(model, frames, generator=None) -> torch.Tensor:
    """The condition (N, n_obs_steps * features) of frame histories (N, n_obs_steps, 96, 96, 3)
    uint8 by the pixel ``network``'s encoder (randomly shifted when ``generator`` is given)."""
    return model["encoder"](frames.flatten(0, 1), generator).reshape(len(frames), -1)


class MinMax:
    """Per-dimension affine map of [low, high] onto [-1, 1] (a dimension of range < 1e-6: onto -1)."""

    def __init__(self, low, high):
        self.low, self.high = np.asarray(low, np.float32), np.asarray(high, np.float32)
        self.scale = 2.0 / np.maximum(self.high - self.low, 1e-6)

    @classmethod
    def fit(cls, x, keep: int = 1) -> "MinMax":
        """Over all axes of ``x`` but its last ``keep`` (one range per entry of those)."""
        flat = np.asarray(x, np.float32).reshape(-1, *np.shape(x)[len(np.shape(x)) - keep:])
        return cls(flat.min(0), flat.max(0))

    def __call__(self, x) -> np.ndarray:
        return ((np.asarray(x, np.float32) - self.low) * self.scale - 1.0).astype(np.float32)

    def inverse(self, y) -> np.ndarray:
        return (np.asarray(y, np.float32) + 1.0) / self.scale + self.low

    def to_json(self) -> dict:
        return {"low": self.low.tolist(), "high": self.high.tolist()}


def edge_padded(targets, mask) -> np.ndarray:
    """Chunks (T, H, 2) with the entries where ``mask`` (T, H) is False (past the episode's
    end: a suffix) replaced by the last valid entry."""
    last = mask.sum(1) - 1
    padded = np.array(targets, copy=True)
    fill = np.broadcast_to(padded[np.arange(len(padded)), last][:, None], padded.shape)
    padded[~mask] = fill[~mask]
    return padded


def label_kind(predict: str) -> str:
    """The dataset label (BC's ``predict``) a chunk entry of ``predict`` is made of."""
    return "target" if predict == "relative" else predict


def chunk_labels(padded, pusher, predict: str) -> np.ndarray:
    """The chunks (T, H, 2) the denoiser learns, from the edge-padded dataset labels (T, H, 2)
    and the pusher at each step (T, 2), both over the workspace half width: ``relative``
    subtracts the pusher at the chunk's start; the other kinds are the labels."""
    return np.asarray(padded - pusher[:, None] if predict == "relative" else padded, np.float32)


def history_index(ends, n_obs_steps: int) -> np.ndarray:
    """For every step t, the steps t - n_obs_steps + 1 .. t clipped to its episode's start: (T, n_obs_steps)."""
    ends = np.asarray(ends, np.int64)
    steps = np.arange(int(ends[-1]))
    starts = np.repeat(np.concatenate([[0], ends[:-1]]), np.diff(ends, prepend=0))
    offsets = np.arange(n_obs_steps) - (n_obs_steps - 1)
    return np.maximum(steps[:, None] + offsets, starts[:, None])


def noise_loss(model, ddpm, chunks, cond, valid, generator) -> torch.Tensor:
    """DDPM's loss: mean squared error of the predicted noise over the chunk steps within
    the episode (``valid`` (B, H, 1)), for normalised chunks (B, H, 2) noised to uniform
    random steps, the noise and steps drawn from ``generator``."""
    noise = torch.randn(chunks.shape, generator=generator)
    steps = torch.randint(0, ddpm.config.num_train_timesteps, (len(chunks),), generator=generator)
    return masked_mse(model(ddpm.add_noise(chunks, noise, steps), steps, cond), noise, valid)


def mean_loss(model, ddpm, chunks, condition, valid, seed: int) -> float:
    """``noise_loss`` over all samples, with noise of a fixed ``seed`` (comparable across
    training); ``condition(rows)``: the condition of the samples ``rows`` (a slice)."""
    generator = torch.Generator().manual_seed(int(seed))
    model.eval()
    parts = [slice(i, i + EVAL_BATCH) for i in range(0, len(chunks), EVAL_BATCH)]
    with torch.no_grad():
        total = sum(float(noise_loss(unet_of(model), ddpm, chunks[p], condition(p), valid[p], generator))
                    * float(valid[p].sum()) for p in parts)
    return total / float(valid.sum())


def sample(model, ddim, cond, horizon: int, generator) -> torch.Tensor:
    """Normalised chunks (N, horizon, 2) for conditions (N, cond_dim) by DDIM from noise drawn by ``generator``."""
    x = torch.randn((len(cond), horizon, 2), generator=generator)
    with torch.no_grad():
        for t in ddim.timesteps:
            x = ddim.step(model(x, t, cond), t, x, generator=generator).prev_sample
    return x


def train_epoch(model, ddpm, chunks, condition, valid, optimizer, schedule, ema, generator, batch_size: int,
                steps: int) -> float:
    """One epoch of ``steps`` AdamW minibatches of ``noise_loss`` in a random order (``condition(rows,
    generator)``: the samples' condition), each followed by the schedule's and the EMA's step;
    returns the mean loss."""
    model.train()
    order, total = torch.randperm(len(chunks), generator=generator), 0.0
    for b in range(steps):
        batch = order[b * batch_size : (b + 1) * batch_size]
        loss = noise_loss(unet_of(model), ddpm, chunks[batch], condition(batch, generator), valid[batch], generator)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()
        ema.step(model.parameters())
        total += loss.item()
    return total / steps


def train_diffusion(dataset, out, seed: int = 0, torch_threads: int = 1, progress: bool = True,
                    obs_type: str = "state", **settings) -> dict:
    """Fit the denoiser on the replay buffer ``dataset`` (a ``demos.zarr`` or a ``logpush
    demos`` output directory) and save it in ``out``; settings: DEFAULTS; ``obs_type``
    ``pixels`` trains the frame encoder with it (the dataset needs its frames, ``data/img``).
    Returns the run summary (run.json)."""
    from diffusers.optimization import get_cosine_schedule_with_warmup
    from diffusers.training_utils import EMAModel
    from tqdm import tqdm

    check_obs_type(obs_type)
    s = check_settings(settings)
    data, path, params, _, obs, targets, mask = demo_samples(dataset, s["horizon"], label_kind(s["predict"]),
                                                             obs_type, s["episodes"])
    labels = chunk_labels(edge_padded(targets, mask), data.data["state"][:, :2] / params.workspace, s["predict"])
    chunk_norm = MinMax.fit(labels, keep=2 if s["predict"] == "relative" else 1)
    chunks, valid = torch.from_numpy(chunk_norm(labels)), torch.from_numpy(mask[..., None])
    history = torch.from_numpy(history_index(data.meta["episode_ends"], s["n_obs_steps"]))
    torch.manual_seed(int(seed))
    torch.set_num_threads(int(torch_threads))
    model = network(s, obs.shape[-1], obs_type, params.workspace)
    if obs_type == "pixels":
        obs_norm, frames = None, torch.from_numpy(np.ascontiguousarray(obs))

        def condition(rows, generator=None):
            return encoded(model, frames[history[rows]], generator)
    else:
        obs_norm = MinMax.fit(obs)
        cond = torch.from_numpy(obs_norm(obs))[history].flatten(1)  # (T, n_obs_steps * n_obs)

        def condition(rows, generator=None):
            return cond[rows]
    ddpm, _ = schedulers(s)
    initial_loss = mean_loss(model, ddpm, chunks, condition, valid, seed)
    steps_per_epoch = max(len(chunks) // s["batch_size"], 1)
    optimizer = torch.optim.AdamW(model.parameters(), lr=s["lr"], betas=(0.95, 0.999), weight_decay=s["weight_decay"],
                                  foreach=True)
    schedule = get_cosine_schedule_with_warmup(optimizer, int(s["warmup_steps"]), s["epochs"] * steps_per_epoch)
    ema = EMAModel(model.parameters(), power=s["ema_power"], use_ema_warmup=True)
    generator = torch.Generator().manual_seed(int(seed))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = {"dataset": stored_path(path), "obs_type": obs_type, "seed": int(seed), "torch_threads": int(torch_threads),
              **s}
    resumed = checkpoints.load(out / checkpoints.CHECKPOINT_FILE, record)
    epoch_losses, first, before = [], 0, 0.0
    if resumed is not None:
        if resumed["epoch"] == s["epochs"] - 1 and (out / RUN_FILE).is_file():
            return read_run(out, "diffusion")  # finished: kept as it is
        checkpoints.restore_torch_training(resumed, model, optimizer, schedule, generator)
        ema.load_state_dict(resumed["ema"])
        epoch_losses, first, before = resumed["epoch_losses"], resumed["epoch"] + 1, resumed["wall_time_s"]
    start = time.perf_counter() - before
    for epoch in tqdm(range(first, s["epochs"]), desc="diffusion", unit="epoch", disable=not progress,
                      initial=first, total=s["epochs"]):
        epoch_losses.append(train_epoch(model, ddpm, chunks, condition, valid, optimizer, schedule, ema, generator,
                                        s["batch_size"], steps_per_epoch))
        checkpoints.save(out / checkpoints.CHECKPOINT_FILE, record, checkpoints.torch_training(
            model, optimizer, schedule, generator, ema=ema.state_dict(), epoch=epoch, epoch_losses=epoch_losses,
            wall_time_s=time.perf_counter() - start))
    wall = time.perf_counter() - start
    ema.copy_to(model.parameters())
    summary = {
        "algo": "diffusion",
        "obs_type": obs_type,
        "env_id": data.attrs["env_id"],
        "rho": float(data.attrs["rho"]),
        "dataset": stored_path(path),
        "samples": int(len(chunks)),
        "settings": {**s, "down_dims": list(s["down_dims"])},
        "seed": int(seed),
        "parameters": int(sum(p.numel() for p in model.parameters())),
        "obs_norm": None if obs_norm is None else obs_norm.to_json(),
        "chunk_norm": chunk_norm.to_json(),
        "initial_loss": initial_loss,
        "final_loss": mean_loss(model, ddpm, chunks, condition, valid, seed),
        "epoch_losses": epoch_losses,
        "gradient_steps": s["epochs"] * steps_per_epoch,
        "torch_threads": int(torch_threads),
        "wall_time_s": wall,
        **dataset_record(data, path, params),
    }
    save_model(out, model, summary)
    return summary


def is_diffusion_model(model_dir) -> bool:
    """Whether ``model_dir`` holds a model saved by ``train_diffusion``."""
    return saved_algo(model_dir) == "diffusion"


class DiffusionAgent:
    """A trained diffusion policy as a controller: ``reset()``, ``act(obs)`` with obs a state
    observation (n_obs,) or frame (96, 96, 3), or a batch of them (``batched = True``),
    actions (2,) or (N, 2) in [-1, 1].  Per env it keeps the last ``n_obs_steps``
    observations (the first repeated at the start) and its chunk, whose first ``execute``
    entries it plays in order before sampling again; ``reset()`` restarts the noise stream
    from ``seed``.  ``acting_time_s`` and ``acted_steps`` add up the time in ``act`` and the
    env steps (batch rows) it served."""

    batched = True

    def __init__(self, model, run: dict, settings: dict, seed: int = 0):
        self.model, self.s, self.seed = model.eval(), settings, int(seed)
        self.obs_type = run.get("obs_type", "state")
        self.obs_norm = None if self.obs_type == "pixels" else MinMax(**run["obs_norm"])
        self.chunk_norm = MinMax(**run["chunk_norm"])
        self.single = (IMAGE_SIZE, IMAGE_SIZE, 3) if self.obs_type == "pixels" else (len(self.obs_norm.low),)
        self.env_id, self.rho, self.workspace = run["env_id"], run["rho"], run["workspace"]
        self.target = (run["workspace"], run["u_max"]) if settings["predict"] != "action" else None
        self.ddim = schedulers(settings)[1]
        self.generator = torch.Generator()
        self.acting_time_s, self.acted_steps = 0.0, 0
        self.reset()

    @classmethod
    def load(cls, model_dir, seed: int = 0, torch_threads: int | None = 1, **overrides) -> "DiffusionAgent":
        """The agent saved by ``train_diffusion`` in ``model_dir``; ``overrides`` (``execute``,
        ``inference_steps``) replace the trained settings.  ``torch_threads`` sets torch's
        (process-wide) thread count unless None."""
        model_dir = Path(model_dir)
        run = read_run(model_dir, "diffusion")
        check_acting(overrides)
        s = check_settings({**run["settings"], **overrides})
        if torch_threads is not None:
            torch.set_num_threads(int(torch_threads))
        obs_type = run.get("obs_type", "state")
        n_obs = 0 if obs_type == "pixels" else len(run["obs_norm"]["low"])
        model = network(s, n_obs, obs_type, run["workspace"])
        model.load_state_dict(torch.load(model_dir / MODEL_FILE, weights_only=True))
        return cls(model, run, s, seed)

    def reset(self) -> None:
        """Start of the tasks: forget histories and chunks, restart the noise stream."""
        self.generator.manual_seed(self.seed)
        self._history = self._chunks = self._index = None

    def pusher(self, obs) -> np.ndarray:
        """The pusher's position (N, 2), m, in observations (N, ...): the state's first two
        entries, or read from the frames."""
        if self.obs_type == "pixels":
            return pusher_from_frames(torch.from_numpy(np.ascontiguousarray(obs)), self.workspace).numpy()
        return np.asarray(obs)[:, :2]

    def plan(self, history) -> np.ndarray:
        """Chunks (N, horizon, 2) in the dataset's label units (env actions, or commanded positions
        over the workspace half width) for observation histories (N, n_obs_steps, *observation)."""
        with torch.no_grad():
            if self.obs_type == "pixels":
                cond = encoded(self.model, torch.from_numpy(np.ascontiguousarray(history)))
            else:
                cond = torch.from_numpy(self.obs_norm(history)).flatten(1)
        normalised = sample(unet_of(self.model), self.ddim, cond, self.s["horizon"], self.generator).numpy()
        chunks = self.chunk_norm.inverse(normalised)
        if self.s["predict"] == "relative":  # back from relative to the pusher where the chunk starts
            chunks = chunks + self.pusher(history[:, -1])[:, None] / self.workspace
        return chunks

    def act(self, obs) -> np.ndarray:
        start = time.perf_counter()
        obs = np.asarray(obs, np.uint8 if self.obs_type == "pixels" else np.float32)
        k = len(self.single)
        if obs.shape[-k:] != self.single or obs.ndim not in (k, k + 1):
            raise ValueError(f"{self.obs_type} observation must have shape {self.single} or (N, *{self.single}), "
                             f"got shape {obs.shape}")
        batch = obs if obs.ndim > k else obs[None]
        if self._history is None or len(self._history) != len(batch):
            self._history = np.repeat(batch[:, None], self.s["n_obs_steps"], axis=1)
            self._chunks = np.zeros((len(batch), self.s["horizon"], 2), np.float32)
            self._index = np.full(len(batch), self.s["execute"])
        else:
            self._history = np.concatenate([self._history[:, 1:], batch[:, None]], axis=1)
        due = self._index >= self.s["execute"]
        if due.any():
            self._chunks[due], self._index[due] = self.plan(self._history[due]), 0
        rows = np.arange(len(batch))
        action = command_action(self._chunks[rows, self._index], self.pusher(batch), self.target)
        self._index += 1
        self.acting_time_s += time.perf_counter() - start
        self.acted_steps += len(batch)
        return action if obs.ndim > k else action[0]


def dp_score(rows) -> float:
    """Diffusion Policy's push-T score of evaluation rows (with ``max_coverage``): the mean
    over episodes of the largest coverage over the episode clipped to [0, 1] over 0.95."""
    return float(np.mean([np.clip(r["max_coverage"] / THRESHOLD, 0.0, 1.0) for r in rows]))


def evaluate_diffusion(model_dir, n_tasks: int | None = None, rho=None, progress: bool = True,
                       suite: str | None = None, seed: int = 0) -> dict:
    """The diffusion agent in ``model_dir`` on ``suite`` (default its env's test suite) at
    ``rho`` (default: the dataset's): ``bc.evaluate_loaded``'s summary (success with a 95%
    bootstrap interval over tasks, per-task rows) plus ``dp_score`` and the acting time
    per env step (ms, amortised over the batch)."""
    from .bc import evaluate_loaded

    agent = DiffusionAgent.load(model_dir, seed=seed)
    result = evaluate_loaded(agent, model_dir, n_tasks, rho, progress, suite)
    return {**result, "dp_score": dp_score(result["rows"]),
            "acting_ms_per_env_step": 1e3 * agent.acting_time_s / max(agent.acted_steps, 1)}
