"""Behaviour cloning of planner demonstrations with action chunks.

``train_bc(dataset, out)`` fits a small MLP (torch) that maps the env's ``state``
observation (pusher x, y, block x, y[, cos, sin], m) to the next ``chunk`` actions
(each in [-1, 1]^2), by mean squared error, on a replay buffer written by
``logpush demos`` (``agents.imitation.datasets``).  ``BCAgent`` executes the first ``execute``
actions of each predicted chunk, then predicts again, as Diffusion Policy does (Chi et
al., RSS 2023; there 16 predicted, 8 executed, with a diffusion head instead of a
regression one).  Chunk steps past an episode's end are left out of the loss (padding
them with zeros taught the policy to stop just short of the goal, where every
demonstration ends).
``obs_noise`` (observation units: m, and 1 for cos/sin) adds Gaussian noise to the
training inputs (augmentation against small drifts off the demonstrated states).

Why our own: LeRobot's policies (ACT, Diffusion Policy) need torchvision, which does
not import beside this project's torch; the ``imitation`` package's BC predicts single
actions.  This module is one regression network, a training loop and a controller.

``out`` receives ``model.pt`` (weights), ``run.json`` (settings, normalization, the
dataset's planning time and this training time) and, after every epoch, ``checkpoint.pkl``
(``agents.checkpoints``), from which the same call rerun on the same ``out`` resumes.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import torch

from logpush_env import functional as F

from .. import checkpoints
from ..evaluation.runs import saved_algo, stored_path
from ..evaluation.stored_files import read_json
from ..rl.pixel_encoder import conv_encoder, pusher_from_frames
from .datasets import IMAGE_SIZE as PIXELS
from .datasets import config_of, read_zarr, replay_path

MODEL_FILE, RUN_FILE = "model.pt", "run.json"
DEFAULTS = dict(chunk=8, execute=4, hidden=(512, 512, 512), epochs=600, batch_size=256, lr=1e-3, weight_decay=1e-6,
                obs_noise=0.0, predict="target", episodes=None)  # episodes: the dataset's first N (None: all)
PREDICT = ("action", "target")  # what a chunk holds: env actions, or commanded pusher positions
OBS_TYPES = ("state", "pixels")  # the env's observation the policy reads
PIXEL_EPOCHS = 30  # the default epochs on pixels (each epoch is about 100x the state MLP's)


def observations(params, states, goal) -> np.ndarray:
    """The env's ``state`` observations (T, n_obs) float32 of dataset states (T, 5) with ``goal`` (3,)."""
    config = F.Config()
    sigma = jnp.zeros(params.n_rows)
    qs = jnp.asarray(config_of(params, states))
    obs = jax.vmap(lambda q: F.observe(params, config, F.State(q, sigma, jnp.asarray(goal))))(qs)
    return np.asarray(obs, np.float32)


def chunk_targets(actions, ends, chunk: int):
    """For every step t, its episode's actions t .. t + chunk - 1: targets (T, chunk, 2)
    (zeros past the episode's end) and mask (T, chunk) (False there)."""
    out = np.zeros((len(actions), chunk, 2), np.float32)
    mask = np.zeros((len(actions), chunk), bool)
    start = 0
    for end in ends:
        for k in range(chunk):
            out[start : end - k, k] = actions[start + k : end]
            mask[start : end - k, k] = True
        start = int(end)
    return out, mask


class ChunkPolicy(torch.nn.Module):
    """MLP: normalized observation (n_obs,) -> ``chunk`` actions (chunk, 2) in [-1, 1]."""

    def __init__(self, n_obs: int, chunk: int, hidden=(256, 256)):
        super().__init__()
        layers, width = [], n_obs
        for size in hidden:
            layers += [torch.nn.Linear(width, size), torch.nn.ReLU()]
            width = size
        layers.append(torch.nn.Linear(width, 2 * chunk))
        self.net = torch.nn.Sequential(*layers)
        self.chunk = chunk

    def forward(self, obs):
        return torch.tanh(self.net(obs)).reshape(*obs.shape[:-1], self.chunk, 2)


class PixelChunkPolicy(torch.nn.Module):
    """Frames (N, 96, 96, 3) uint8 -> ``chunk`` entries (N, chunk, 2) in [-1, 1]: a small CNN
    (four 3x3/5x5 convolutions to 24 x 24 maps, a spatial softmax) plus the pusher position
    read from the frame (``pusher_from_frames``, over the half width ``workspace``, m),
    then an MLP of ``hidden``."""

    def __init__(self, chunk: int, hidden=(256, 256), workspace: float = 0.4, channels: int = 16):
        super().__init__()
        self.encoder = conv_encoder(channels)
        self.head = ChunkPolicy(2 * channels + 2, chunk, hidden)
        self.chunk, self.workspace = chunk, float(workspace)

    def forward(self, frames):
        x = frames.to(torch.float32).permute(0, 3, 1, 2) / 255.0
        pusher = pusher_from_frames(frames, self.workspace) / self.workspace
        return self.head(torch.cat([self.encoder(x), pusher], dim=-1))


def masked_mse(prediction, target, mask):
    """Mean squared error over the entries where ``mask`` (broadcast) is True."""
    mask = mask.expand_as(target).to(target.dtype)
    return torch.sum(mask * (prediction - target) ** 2) / torch.clamp(mask.sum(), min=1.0)


def _check_settings(settings: dict) -> dict:
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown BC setting(s) {sorted(unknown)}; known: {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **settings}
    for name in ("chunk", "execute", "epochs", "batch_size"):
        if isinstance(s[name], bool) or not isinstance(s[name], int) or s[name] < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {s[name]!r}")
    if s["execute"] > s["chunk"]:
        raise ValueError(f"execute ({s['execute']}) must be at most chunk ({s['chunk']})")
    if not all(isinstance(h, int) and h >= 1 for h in s["hidden"]):
        raise ValueError(f"hidden must be a sequence of integers >= 1, got {s['hidden']!r}")
    for name in ("lr", "weight_decay", "obs_noise"):
        if not (isinstance(s[name], (int, float)) and s[name] >= 0):
            raise ValueError(f"{name} must be a number >= 0, got {s[name]!r}")
    if s["predict"] not in PREDICT:
        raise ValueError(f"predict must be one of {list(PREDICT)}, got {s['predict']!r}")
    s["hidden"] = tuple(s["hidden"])
    return s


def check_obs_type(obs_type: str) -> str:
    if obs_type not in OBS_TYPES:
        raise ValueError(f"unknown obs_type {obs_type!r} for behaviour cloning; choose one of {list(OBS_TYPES)}")
    return obs_type


def demo_samples(dataset, chunk: int, predict: str = "target", obs_type: str = "state", episodes=None):
    """The training samples of a replay buffer (a ``demos.zarr`` or a ``logpush demos``
    output directory), of its first ``episodes`` (None: all): ``(data, path, params, goal,
    obs, labels (T, chunk, 2), mask (T, chunk))``, obs the env's ``state`` observations (T,
    n_obs) float32 or its ``pixels`` frames (T, 96, 96, 3) uint8 (``data/img``), labels in
    the model's units (``label_scale``)."""
    check_obs_type(obs_type)
    if dataset is None:
        raise ValueError("behaviour cloning needs a dataset (a `logpush demos` output directory), got None")
    path = replay_path(dataset)
    data = read_zarr(path, images=obs_type == "pixels")
    if episodes is not None:
        data = data.first(episodes)
    env = gym.make(data.attrs["env_id"]).unwrapped
    goals = np.repeat(data.meta["goal"], np.diff(data.meta["episode_ends"], prepend=0), axis=0)
    if obs_type == "pixels":
        if "img" not in data.data:
            raise ValueError(f"{str(path)!r} has no data/img frames (made with --no-images): cannot train on pixels")
        obs = data.data["img"]
    elif not np.allclose(goals, goals[0]):
        raise ValueError("BC on the state observation needs one goal for all episodes (the env's fixed goal)")
    else:
        obs = observations(env.params, data.data["state"], goals[0])
    labels = data.data["action"] if predict == "action" else data.data["target"]
    targets, mask = chunk_targets(labels / label_scale(env.params, predict), data.meta["episode_ends"], chunk)
    return data, path, env.params, goals[0], obs, targets, mask


def label_scale(params, predict: str) -> float:
    """What a chunk entry is divided by: 1 for env actions, the workspace half width (m) for
    commanded positions."""
    return 1.0 if predict == "action" else float(params.workspace)


def fit(policy, inputs, targets, mask, s: dict, seed: int = 0, noise=None, progress: bool = True,
        desc: str = "bc", checkpoint: tuple | None = None):
    """Train ``policy`` in place on ``inputs`` (a tuple of tensors, first axis the sample),
    ``targets`` (T, chunk, 2) and ``mask`` (T, chunk, 1) by masked MSE (AdamW, cosine
    learning rate over ``s["epochs"]``); ``noise`` (per input of ``inputs[0]``, or None):
    the std of Gaussian input noise.  ``checkpoint``: (path, record), to write
    ``agents.checkpoints`` after every epoch and resume from the last one (to the bit).
    Returns (final loss over all samples, wall time s)."""
    from tqdm import tqdm

    optimizer = torch.optim.AdamW(policy.parameters(), lr=s["lr"], weight_decay=s["weight_decay"])
    steps_per_epoch = max(len(targets) // s["batch_size"], 1)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, s["epochs"] * steps_per_epoch)
    generator = torch.Generator().manual_seed(int(seed))
    first, before = 0, 0.0
    resumed = checkpoints.load(*checkpoint) if checkpoint else None
    if resumed is not None:
        checkpoints.restore_torch_training(resumed, policy, optimizer, schedule, generator)
        first, before = resumed["epoch"] + 1, resumed["wall_time_s"]
    policy.train()
    start = time.perf_counter() - before
    for epoch in tqdm(range(first, s["epochs"]), desc=desc, unit="epoch", disable=not progress, initial=first,
                      total=s["epochs"]):
        order = torch.randperm(len(targets), generator=generator)
        for b in range(steps_per_epoch):
            batch = order[b * s["batch_size"] : (b + 1) * s["batch_size"]]
            x = [a[batch] for a in inputs]
            if noise is not None:
                x[0] = x[0] + noise * torch.randn(x[0].shape, generator=generator, dtype=x[0].dtype)
            loss = masked_mse(policy(*x), targets[batch], mask[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
        if checkpoint:
            checkpoints.save(*checkpoint, checkpoints.torch_training(policy, optimizer, schedule, generator, epoch=epoch,
                                                                     wall_time_s=time.perf_counter() - start))
    wall = time.perf_counter() - start
    policy.eval()
    with torch.no_grad():
        total = sum(float(masked_mse(policy(*[a[i : i + 4096] for a in inputs]), targets[i : i + 4096],
                                     mask[i : i + 4096])) * float(mask[i : i + 4096].sum())
                    for i in range(0, len(targets), 4096))
    return total / max(float(mask.sum()), 1.0), wall


def save_model(out, policy, summary: dict) -> Path:
    """Write ``model.pt`` and ``run.json`` (``summary``) into ``out``; returns ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.save(policy.state_dict(), out / MODEL_FILE)
    (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
    return out


def dataset_planning_time(path: Path, data) -> float:
    """The planning time (s) that made ``data`` (read from ``path``): the ``demos.json`` beside a
    whole dataset, else its episodes' sum (a part of it, or no demos.json)."""
    made = path.parent / "demos.json"
    whole = made.is_file() and "first_of" not in data.attrs
    return float(json.loads(made.read_text())["planning_time_s"] if whole else data.meta["planning_time_s"].sum())


def dataset_record(data, path: Path, params) -> dict:
    """The run.json entries of the dataset ``data`` read from ``path`` with env ``params``:
    episodes, workspace and u_max (m), the planning time that made it (s), torch's version."""
    return {"episodes": int(data.n_episodes), "workspace": float(params.workspace), "u_max": float(params.u_max),
            "dataset_planning_time_s": dataset_planning_time(path, data), "versions": {"torch": torch.__version__}}


def read_run(model_dir, algo: str) -> dict:
    """The run.json of ``model_dir``, a ValueError where there is none or it is of another ``algo``."""
    run_path = Path(model_dir) / RUN_FILE
    if not run_path.is_file():
        raise ValueError(f"no {RUN_FILE} in model directory {str(model_dir)!r}: not a {algo} training output")
    run = read_json(run_path)
    if run.get("algo") != algo:
        raise ValueError(f"{str(model_dir)!r} holds a {run.get('algo')!r} model, not {algo!r}")
    return run


def train_bc(dataset, out, seed: int = 0, torch_threads: int = 1, progress: bool = True, obs_type: str = "state",
             **settings) -> dict:
    """Fit the chunk policy on the replay buffer ``dataset`` (a ``demos.zarr`` or a
    ``logpush demos`` output directory) and save it in ``out``; settings: DEFAULTS
    (on ``pixels``, ``PIXEL_EPOCHS`` epochs unless given; no ``obs_noise``).
    Returns the run summary (run.json)."""
    check_obs_type(obs_type)
    if obs_type == "pixels":
        settings = {"epochs": PIXEL_EPOCHS, **settings}
    s = _check_settings(settings)
    if obs_type == "pixels" and s["obs_noise"] > 0:
        raise ValueError(f"obs_noise is for the state observation, got obs_noise={s['obs_noise']!r} on pixels")
    data, path, params, _, obs, targets, mask = demo_samples(dataset, s["chunk"], s["predict"], obs_type, s["episodes"])
    torch.manual_seed(int(seed))
    torch.set_num_threads(int(torch_threads))
    if obs_type == "pixels":
        mean = std = np.zeros(0, np.float32)  # frames need no normalization (the network scales them)
        policy = PixelChunkPolicy(s["chunk"], s["hidden"], params.workspace)
        x, noise = torch.from_numpy(np.ascontiguousarray(obs)), None
    else:
        mean, std = obs.mean(0), obs.std(0) + 1e-6
        policy = ChunkPolicy(obs.shape[1], s["chunk"], s["hidden"])
        x = torch.from_numpy((obs - mean) / std)
        noise = torch.from_numpy((s["obs_noise"] / std).astype(np.float32))  # zeros still draw: same stream
    record = {"dataset": stored_path(path), "obs_type": obs_type, "seed": int(seed), "torch_threads": int(torch_threads),
              **s}
    Path(out).mkdir(parents=True, exist_ok=True)
    final_loss, wall = fit(policy, (x,), torch.from_numpy(targets), torch.from_numpy(mask[..., None]), s, seed,
                           noise, progress, checkpoint=(Path(out) / checkpoints.CHECKPOINT_FILE, record))
    summary = {
        "algo": "bc",
        "obs_type": obs_type,
        "env_id": data.attrs["env_id"],
        "rho": float(data.attrs["rho"]),
        "dataset": stored_path(path),
        "samples": int(len(x)),
        "settings": {**s, "hidden": list(s["hidden"])},
        "seed": int(seed),
        "obs_mean": mean.tolist(),
        "obs_std": std.tolist(),
        "final_loss": final_loss,
        "wall_time_s": wall,
        **dataset_record(data, path, params),
    }
    save_model(out, policy, summary)
    return summary


def is_bc_model(model_dir) -> bool:
    """Whether ``model_dir`` holds a model saved by ``train_bc``."""
    return saved_algo(model_dir) == "bc"


def command_action(entries, pusher, target) -> np.ndarray:
    """Env actions (N, 2) of chunk entries (N, 2) with the pusher at ``pusher`` (N, 2), m:
    with ``target`` = (w, u_max) (m, m) a commanded position (over the half width w)
    becomes the move to it, clipped; with None the entries are the actions."""
    if target is None:
        return np.asarray(entries)
    w, u_max = target
    return np.clip((w * np.asarray(entries) - np.asarray(pusher)) / u_max, -1.0, 1.0)


class BCAgent:
    """A trained chunk policy as a controller: ``reset()``, ``act(obs)`` with obs (n_obs,)
    or a batch (N, n_obs) (``batched = True``), actions (2,) or (N, 2) in [-1, 1].  It
    predicts a chunk every ``execute`` steps and plays it."""

    batched = True

    def __init__(self, policy: ChunkPolicy, mean, std, execute: int, env_id: str, rho: float, target=None,
                 obs_type: str = "state"):
        self.policy, self.execute, self.target = policy.eval(), int(execute), target
        self.mean, self.std = np.asarray(mean, np.float32), np.asarray(std, np.float32)
        self.env_id, self.rho, self.obs_type = env_id, rho, check_obs_type(obs_type)
        self.reset()

    @classmethod
    def load(cls, model_dir, execute: int | None = None, torch_threads: int | None = 1) -> "BCAgent":
        """The agent saved by ``train_bc`` in ``model_dir``; ``execute`` given here replaces
        the trained setting.  ``torch_threads`` sets torch's (process-wide) thread count
        unless None: one sample per call runs fastest on one thread (here 78 us per step
        against 590 us on two busy cores)."""
        model_dir = Path(model_dir)
        run = read_run(model_dir, "bc")
        s = _check_settings({**run["settings"], **({} if execute is None else {"execute": execute})})
        if torch_threads is not None:
            torch.set_num_threads(int(torch_threads))
        obs_type = run.get("obs_type", "state")
        if obs_type == "pixels":
            policy = PixelChunkPolicy(s["chunk"], tuple(s["hidden"]), run["workspace"])
        else:
            policy = ChunkPolicy(len(run["obs_mean"]), s["chunk"], tuple(s["hidden"]))
        policy.load_state_dict(torch.load(model_dir / MODEL_FILE, weights_only=True))
        target = (run["workspace"], run["u_max"]) if s.get("predict") == "target" else None
        return cls(policy, run["obs_mean"], run["obs_std"], s["execute"], run["env_id"], run["rho"], target, obs_type)

    def reset(self) -> None:
        """Start of a task: forget the chunk."""
        self._chunk, self._index = None, 0

    def chunks(self, obs) -> np.ndarray:
        """The predicted chunks (N, chunk, 2), model units, of observations (N, n_obs) or frames (N, 96, 96, 3)."""
        with torch.no_grad():
            if self.obs_type == "pixels":
                return self.policy(torch.from_numpy(np.ascontiguousarray(obs, np.uint8))).numpy()
            return self.policy(torch.from_numpy((np.asarray(obs, np.float32) - self.mean) / self.std)).numpy()

    def pusher(self, obs) -> np.ndarray:
        """The pusher position (N, 2), m, in observations (N, ...): the state's first two
        entries, or read from the frames."""
        if self.obs_type == "pixels":
            return pusher_from_frames(torch.from_numpy(np.ascontiguousarray(obs, np.uint8)), self.policy.workspace).numpy()
        return np.asarray(obs)[:, :2]

    def to_action(self, entries, pusher) -> np.ndarray:
        return command_action(entries, pusher, self.target)

    def act(self, obs) -> np.ndarray:
        obs = np.asarray(obs)
        single = (len(self.mean),) if self.obs_type == "state" else (PIXELS, PIXELS, 3)
        if obs.shape[-len(single):] != single or obs.ndim not in (len(single), len(single) + 1):
            raise ValueError(f"{self.obs_type} observation must have shape {single} or (N, *{single}), "
                             f"got shape {obs.shape}")
        batch = obs if obs.ndim > len(single) else obs[None]
        if self._chunk is None or self._index >= self.execute or len(self._chunk) != len(batch):
            self._chunk, self._index = self.chunks(batch), 0
        action = self.to_action(self._chunk[:, self._index], self.pusher(batch))
        self._index += 1
        return action if obs.ndim > len(single) else action[0]


def evaluate_bc(model_dir, n_tasks: int | None = None, rho=None, progress: bool = True,
                suite: str | None = None) -> dict:
    """The BC agent in ``model_dir`` on ``suite`` (``"<preset>/<split>"``; default its env's
    test suite) at ``rho`` (default: the dataset's): the summary of ``evaluate.summarize``
    with a 95% bootstrap interval of the success rate over tasks, and the per-task rows."""
    return evaluate_loaded(BCAgent.load(model_dir), model_dir, n_tasks, rho, progress, suite)


def evaluate_loaded(agent, model_dir, n_tasks: int | None = None, rho=None, progress: bool = True,
                    suite: str | None = None) -> dict:
    """``evaluate_bc`` of an agent already loaded from ``model_dir`` (any imitation agent)."""
    from ..evaluation.evaluate import evaluate_agent, summarize
    from ..evaluation.statistics import interval_estimates

    suite, rho, rows, wall = evaluate_agent(agent, suite, n_tasks, rho, progress)
    successes = np.array([[float(r["success"])] for r in rows])
    estimate = interval_estimates({"bc": successes})["bc"]
    return {"model": str(model_dir), "suite": suite.name, "rho": rho, **summarize(rows),
            "success_rate_ci95": estimate["mean_ci"], "wall_time_s": wall, "rows": rows}
