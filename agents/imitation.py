"""Behaviour cloning of planner demonstrations with action chunks.

``train_bc(dataset, out)`` fits a small MLP (torch) that maps the env's ``state``
observation (pusher x, y, block x, y[, cos, sin], m) to the next ``chunk`` actions
(each in [-1, 1]^2), by mean squared error, on a replay buffer written by
``logpush demos`` (``agents.datasets``).  ``BCAgent`` executes the first ``execute``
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
dataset's planning time and this training time).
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

from .datasets import config_of, read_zarr

MODEL_FILE, RUN_FILE = "model.pt", "run.json"
DEFAULTS = dict(chunk=8, execute=4, hidden=(512, 512, 512), epochs=600, batch_size=256, lr=1e-3, weight_decay=1e-6,
                obs_noise=0.0, predict="target")
PREDICT = ("action", "target")  # what a chunk holds: env actions, or commanded pusher positions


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


def train_bc(dataset, out, seed: int = 0, torch_threads: int = 1, progress: bool = True, **settings) -> dict:
    """Fit the chunk policy on the replay buffer ``dataset`` (a ``demos.zarr`` or a
    ``logpush demos`` output directory) and save it in ``out``; settings: DEFAULTS.
    Returns the run summary (run.json)."""
    from tqdm import tqdm

    s = _check_settings(settings)
    if dataset is None:
        raise ValueError("behaviour cloning needs a dataset (a `logpush demos` output directory), got None")
    path = Path(dataset)
    path = path / "demos.zarr" if (path / "demos.zarr").exists() else path
    data = read_zarr(path, images=False)
    env = gym.make(data.attrs["env_id"]).unwrapped
    goals = np.repeat(data.meta["goal"], np.diff(data.meta["episode_ends"], prepend=0), axis=0)
    if not np.allclose(goals, goals[0]):
        raise ValueError("BC on the state observation needs one goal for all episodes (the env's fixed goal)")
    obs = observations(env.params, data.data["state"], goals[0])
    w = env.params.workspace  # targets (m) are predicted over the workspace's half width
    labels = data.data["action"] if s["predict"] == "action" else data.data["target"] / w
    targets, mask = chunk_targets(labels, data.meta["episode_ends"], s["chunk"])
    mean, std = obs.mean(0), obs.std(0) + 1e-6
    torch.manual_seed(int(seed))
    torch.set_num_threads(int(torch_threads))
    policy = ChunkPolicy(obs.shape[1], s["chunk"], s["hidden"])
    optimizer = torch.optim.AdamW(policy.parameters(), lr=s["lr"], weight_decay=s["weight_decay"])
    x, y, m = torch.from_numpy((obs - mean) / std), torch.from_numpy(targets), torch.from_numpy(mask[..., None])
    noise = torch.from_numpy((s["obs_noise"] / std).astype(np.float32))  # augmentation, per normalized input
    steps_per_epoch = max(len(x) // s["batch_size"], 1)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, s["epochs"] * steps_per_epoch)
    generator = torch.Generator().manual_seed(int(seed))
    start = time.perf_counter()
    for _ in tqdm(range(s["epochs"]), desc="bc", unit="epoch", disable=not progress):
        order = torch.randperm(len(x), generator=generator)
        for b in range(steps_per_epoch):
            batch = order[b * s["batch_size"] : (b + 1) * s["batch_size"]]
            inputs = x[batch] + noise * torch.randn(x[batch].shape, generator=generator, dtype=x.dtype)
            loss = masked_mse(policy(inputs), y[batch], m[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
    wall = time.perf_counter() - start
    with torch.no_grad():
        final_loss = float(masked_mse(policy(x), y, m))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.save(policy.state_dict(), out / MODEL_FILE)
    made = path.parent / "demos.json"
    planning = json.loads(made.read_text())["planning_time_s"] if made.is_file() else float(
        data.meta["planning_time_s"].sum())
    summary = {
        "algo": "bc",
        "env_id": data.attrs["env_id"],
        "rho": float(data.attrs["rho"]),
        "dataset": str(path),
        "episodes": int(data.n_episodes),
        "samples": int(len(x)),
        "settings": {**s, "hidden": list(s["hidden"])},
        "seed": int(seed),
        "obs_mean": mean.tolist(),
        "obs_std": std.tolist(),
        "workspace": float(w),
        "u_max": float(env.params.u_max),
        "final_loss": final_loss,
        "wall_time_s": wall,
        "dataset_planning_time_s": float(planning),
        "versions": {"torch": torch.__version__},
    }
    (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
    return summary


def is_bc_model(model_dir) -> bool:
    """Whether ``model_dir`` holds a model saved by ``train_bc``."""
    path = Path(model_dir) / RUN_FILE
    return path.is_file() and json.loads(path.read_text()).get("algo") == "bc"


class BCAgent:
    """A trained chunk policy as a controller: ``reset()``, ``act(obs)`` with obs (n_obs,)
    or a batch (N, n_obs) (``batched = True``), actions (2,) or (N, 2) in [-1, 1].  It
    predicts a chunk every ``execute`` steps and plays it."""

    batched = True

    def __init__(self, policy: ChunkPolicy, mean, std, execute: int, env_id: str, rho: float, target=None):
        self.policy, self.execute, self.target = policy.eval(), int(execute), target
        self.mean, self.std = np.asarray(mean, np.float32), np.asarray(std, np.float32)
        self.env_id, self.rho = env_id, rho
        self.reset()

    @classmethod
    def load(cls, model_dir, execute: int | None = None, torch_threads: int | None = 1) -> "BCAgent":
        """The agent saved by ``train_bc`` in ``model_dir``; ``execute`` given here replaces
        the trained setting.  ``torch_threads`` sets torch's (process-wide) thread count
        unless None: one sample per call runs fastest on one thread (here 78 us per step
        against 590 us on two busy cores)."""
        model_dir = Path(model_dir)
        run_path = model_dir / RUN_FILE
        if not run_path.is_file():
            raise ValueError(f"no {RUN_FILE} in model directory {str(model_dir)!r}: not a BC training output")
        run = json.loads(run_path.read_text())
        if run.get("algo") != "bc":
            raise ValueError(f"{str(model_dir)!r} holds a {run.get('algo')!r} model, not 'bc'")
        s = _check_settings({**run["settings"], **({} if execute is None else {"execute": execute})})
        if torch_threads is not None:
            torch.set_num_threads(int(torch_threads))
        policy = ChunkPolicy(len(run["obs_mean"]), s["chunk"], tuple(s["hidden"]))
        policy.load_state_dict(torch.load(model_dir / MODEL_FILE, weights_only=True))
        target = (run["workspace"], run["u_max"]) if s.get("predict") == "target" else None
        return cls(policy, run["obs_mean"], run["obs_std"], s["execute"], run["env_id"], run["rho"], target)

    def reset(self) -> None:
        """Start of a task: forget the chunk."""
        self._chunk, self._index = None, 0

    def act(self, obs) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if obs.shape[-1] != len(self.mean):
            raise ValueError(f"observation must have {len(self.mean)} entries, got shape {obs.shape}")
        if self._chunk is None or self._index >= self.execute or len(self._chunk) != len(np.atleast_2d(obs)):
            with torch.no_grad():
                x = torch.from_numpy((np.atleast_2d(obs) - self.mean) / self.std)
                self._chunk, self._index = self.policy(x).numpy(), 0
        action = self._chunk[:, self._index]
        if self.target is not None:  # a commanded position (over the half width w): the step's action
            w, u_max = self.target
            action = np.clip((w * action - np.atleast_2d(obs)[:, :2]) / u_max, -1.0, 1.0)
        self._index += 1
        return action if obs.ndim == 2 else action[0]


def evaluate_bc(model_dir, n_tasks: int | None = None, rho=None, progress: bool = True,
                suite: str | None = None) -> dict:
    """The BC agent in ``model_dir`` on ``suite`` (``"<preset>/<split>"``; default its env's
    test suite) at ``rho`` (default: the dataset's): the summary of ``evaluate.summarize``
    with a 95% bootstrap interval of the success rate over tasks, and the per-task rows."""
    from .evaluate import evaluate_agent, summarize
    from .statistics import interval_estimates

    suite, rho, rows, wall = evaluate_agent(BCAgent.load(model_dir), suite, n_tasks, rho, progress)
    successes = np.array([[float(r["success"])] for r in rows])
    estimate = interval_estimates({"bc": successes})["bc"]
    return {"model": str(model_dir), "suite": suite.name, "rho": rho, **summarize(rows),
            "success_rate_ci95": estimate["mean_ci"], "wall_time_s": wall, "rows": rows}
