"""A learned reader of the state: keypoints found on gym-pusht-style 96 x 96 frames by a small
CNN, the block's pose fitted to them, ahead of a stored state policy (the learned counterpart
of ``pose_reader``'s colour moments).

Ten keypoints, in m of LogPush's frame: the T's 8 outline vertices and its area centroid
(moving with the block) and the pusher's centre.  The net: five convolutions (the first two
of stride 2, the last two dilated, so that each map sees the whole T and can tell its
corners apart), one 24 x 24 map per keypoint and a spatial softmax over each map (Levine et
al., JMLR 2016): a keypoint is its map's expected cell centre.  It is trained on frames that
LogPush draws (``pose_reader.sample_scenes``; the poses are free labels) by the cross-entropy
of each map against a Gaussian of ``SIGMA`` at the true keypoint (regressing the expected
positions alone had learned no angle after 1,500 updates).  The block's pose is the rigid fit
(2-D Kabsch) of its 9 keypoints to the T's own.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from logpush_env.coverage import outline
from logpush_env.params import preset

from .pose_reader import (BATCH, PIXEL_POINTS, PRESET, SIZE, ReaderAgent, check_frames, draw_scenes,
                          reading_errors, sample_scenes, score_on_tests, store_policy)

MODEL_FILE = "reader.pt"
GRID = 24  # cells per side of each keypoint's map (4 x 4 frame pixels each)
SIGMA = 0.005  # m: the width of the Gaussian each map is trained towards
CHUNK = 2048  # frames drawn at a time (one compiled shape)
DEFAULTS = {"frames": 32768, "updates": 6000, "batch_size": 64, "lr": 1e-3, "channels": 32, "val_frames": 2048,
            "eval_tasks": 100}
BODY = np.vstack([outline(preset(PRESET).boxes), np.zeros((1, 2))])  # (9, 2) the block's keypoints, block frame, m
CELLS = PIXEL_POINTS.reshape(GRID, SIZE // GRID, GRID, SIZE // GRID, 2).mean(axis=(1, 3)).reshape(-1, 2)  # (576, 2) m


def keypoints(q) -> np.ndarray:
    """The keypoints (N, 10, 2), m, of configurations ``q`` (N, 5): the block's 9, then the pusher."""
    q = np.asarray(q, float)
    c, s = np.cos(q[:, 4]), np.sin(q[:, 4])
    rotation = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    block = q[:, None, 2:4] + np.einsum("nij,kj->nki", rotation, BODY)
    return np.concatenate([block, q[:, None, :2]], axis=1)


def fit_pose(points) -> np.ndarray:
    """The block's pose (N, 3) (x, y in m, angle in rad) whose keypoints best fit ``points``
    (N, 9, 2) in least squares (the 2-D Kabsch fit)."""
    points = np.asarray(points, float)
    body = BODY - BODY.mean(axis=0)
    seen = points - points.mean(axis=1, keepdims=True)
    cross = np.sum(body[None, :, 0] * seen[..., 1] - body[None, :, 1] * seen[..., 0], axis=1)
    dot = np.sum(body[None] * seen, axis=(1, 2))
    angle = np.arctan2(cross, dot)
    c, s = np.cos(angle), np.sin(angle)
    mx, my = BODY.mean(axis=0)
    centre = points.mean(axis=1) - np.column_stack([c * mx - s * my, s * mx + c * my])
    return np.column_stack([centre, angle])


class KeypointNet(torch.nn.Module):
    """Frames (N, 3, 96, 96) in [0, 1] to keypoint maps' logits (N, 10, 576) and keypoints (N, 10, 2), m."""

    def __init__(self, channels: int = 32):
        super().__init__()
        c, k = int(channels), len(BODY) + 1
        self.layers = torch.nn.Sequential(
            torch.nn.Conv2d(3, c // 2, 5, 2, 2), torch.nn.ReLU(),
            torch.nn.Conv2d(c // 2, c, 3, 2, 1), torch.nn.ReLU(),
            torch.nn.Conv2d(c, c, 3, 1, 1), torch.nn.ReLU(),
            torch.nn.Conv2d(c, c, 3, 1, 2, dilation=2), torch.nn.ReLU(),
            torch.nn.Conv2d(c, c, 3, 1, 4, dilation=4), torch.nn.ReLU(),
            torch.nn.Conv2d(c, k, 1))
        self.register_buffer("cells", torch.as_tensor(CELLS, dtype=torch.float32))

    def forward(self, x):
        logits = self.layers(x).flatten(2)
        return logits, torch.softmax(logits, -1) @ self.cells


def _inputs(frames) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float() / 255.0


class KeypointReader:
    """A trained ``KeypointNet`` as a reader: ``read_state(frames)`` gives LogPush's state
    observation (N, 6) float32 (pusher x, y, block x, y, cos, sin; m) of frames (N, 96, 96, 3) uint8.
    Unlike the colour moments, it cannot tell that a frame shows no block: it reads a pose anyway."""

    def __init__(self, net: KeypointNet):
        self.net = net.eval()

    @classmethod
    def load(cls, path) -> "KeypointReader":
        stored = torch.load(Path(path) / MODEL_FILE, weights_only=True)
        net = KeypointNet(stored["channels"])
        net.load_state_dict(stored["state"])
        return cls(net)

    def keypoints(self, frames) -> np.ndarray:
        frames = check_frames(frames)
        with torch.no_grad():
            found = [self.net(_inputs(frames[i:i + BATCH]))[1] for i in range(0, len(frames), BATCH)]
        return torch.cat(found).double().numpy() if found else np.zeros((0, len(BODY) + 1, 2))

    def read_state(self, frames) -> np.ndarray:
        points = self.keypoints(frames)
        pose = fit_pose(points[:, :-1])
        return np.column_stack([points[:, -1], pose[:, :2], np.cos(pose[:, 2]), np.sin(pose[:, 2])]).astype(np.float32)


def check_settings(**settings) -> dict:
    unknown = sorted(set(settings) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown keypoint reader setting(s) {unknown}; known: {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **settings}
    for key in ("frames", "updates", "batch_size", "channels", "val_frames", "eval_tasks"):
        low = 0 if key == "eval_tasks" else 1
        if isinstance(s[key], bool) or not isinstance(s[key], (int, float)) or int(s[key]) != s[key] or s[key] < low:
            raise ValueError(f"{key} must be a whole number >= {low}, got {s[key]!r}")
        s[key] = int(s[key])
    if s["channels"] % 2:
        raise ValueError(f"channels must be even, got {s['channels']!r}")
    if not isinstance(s["lr"], (int, float)) or not math.isfinite(s["lr"]) or s["lr"] <= 0:
        raise ValueError(f"lr must be a finite number > 0, got {s['lr']!r}")
    return s


def draw_training_set(params, n: int, rng, progress: bool = True):
    """``n`` scenes (``sample_scenes``) and their frames, drawn CHUNK (or n) at a time: (q (n, 5),
    frames (n, 96, 96, 3))."""
    q = sample_scenes(params, n, rng)
    frames = np.empty((n, SIZE, SIZE, 3), np.uint8)
    size = min(CHUNK, n)
    for i in tqdm(range(0, n, size), desc="drawing frames", unit="chunk", disable=not progress):
        chunk = q[i:i + size]
        padded = np.concatenate([chunk, np.repeat(chunk[-1:], size - len(chunk), axis=0)])  # one shape
        frames[i:i + CHUNK] = draw_scenes(params, padded)[:len(chunk)]
    return q, frames


def train_keypoint_reader(policy, state_policy, out, seed: int = 0, progress: bool = True, **settings) -> dict:
    """Train a keypoint reader on ``frames`` drawn scenes for ``updates`` Adam steps (the step
    size falling to 0 on a cosine), and store it in ``out`` (``reader.pt``) ahead of a copy of
    the state policy ``policy`` loaded from ``state_policy``; run.json holds the settings, the
    reading errors on ``val_frames`` other drawn scenes and the success on ``eval_tasks``
    LogPush test tasks.  Returns the run.json dict."""
    s = check_settings(**settings)
    start = time.perf_counter()
    store_policy(policy, state_policy, out)
    out = Path(out)
    torch.manual_seed(int(seed))
    rng = np.random.default_rng(int(seed))
    params = preset(PRESET)
    q, frames = draw_training_set(params, s["frames"], rng, progress)
    targets = torch.as_tensor(keypoints(q), dtype=torch.float32)
    net = KeypointNet(s["channels"])
    opt = torch.optim.Adam(net.parameters(), s["lr"])
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, s["updates"])
    drawn = time.perf_counter()
    bar = tqdm(range(s["updates"]), desc="keypoint reader", unit="update", disable=not progress)
    for _ in bar:
        idx = rng.integers(0, len(q), s["batch_size"])
        logits, _ = net(_inputs(frames[idx]))
        gap2 = ((targets[torch.from_numpy(idx)][:, :, None] - net.cells[None, None]) ** 2).sum(-1)
        loss = -(torch.softmax(-gap2 / (2 * SIGMA**2), -1) * torch.log_softmax(logits, -1)).sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        schedule.step()
        bar.set_postfix(loss=f"{loss.item():.3f}")
    torch.save({"channels": s["channels"], "state": net.state_dict()}, out / MODEL_FILE)
    reader = KeypointReader(net)
    q_val = sample_scenes(params, s["val_frames"], rng)
    read = reader.read_state(draw_scenes(params, q_val))
    summary = {"algo": "keypoint_reader", "env_id": policy.env_id, "preset": PRESET, "rho": float(policy.rho),
               "obs_type": "gym_pixels", "reader": "learned keypoints (spatial softmax) and a rigid fit",
               "state_policy": Path(state_policy).name, "seed": int(seed), "settings": s, "samples": s["frames"],
               "final_loss": float(loss.item()), "validation": reading_errors(read, q_val),
               "drawing_s": drawn - start, "training_s": time.perf_counter() - drawn,
               "wall_time_s": time.perf_counter() - start}
    return score_on_tests(ReaderAgent(policy, reader.read_state), out, summary, s["eval_tasks"], progress)
