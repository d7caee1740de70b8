"""A pose reader: the block's pose read off gym-pusht-style 96 x 96 frames by its colour (no
learning), ahead of a stored state policy, so that the policy acts on frames alone (the frame
of gym-pusht's ``pixels_agent_pos``; the pusher, too, is read off the frame by its colour).

Each pixel's block share is the unmixing of its RGB into the scene's four colours (the
block's fill, the background, the goal, the agent; ``gym_raster.COLORS``), clipped to [0, 1],
shares under 0.05 dropped and the walls' ring (2 pixels wide) left out.  The block's
position is the shares' centroid (LogPush's block origin is the T's area centroid); its
angle the axis of their largest second moment (the T's spread is 1.7 times larger along its
stem than across), turned so that their third moment along it is negative (the stem's
side).  ``ReaderAgent`` is the reader and its state policy as one batched controller on
frames; ``assemble_reader`` stores one (``logpush train --algo pose_reader``).
"""
from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import torch

from logpush_env.functional import min_gap
from logpush_env.gym_frame import SCALE, points_to_logpush
from logpush_env.gym_raster import COLORS, SCREEN, render_gym_frames
from logpush_env.params import GOAL_ANGLE, preset

from ..evaluation.runs import RUN_FILE
from ..rl.pixel_encoder import pusher_from_frames

POLICY_DIR = "state_policy"  # the copy of the state policy the reader feeds
PRESET = "pusht_gym"  # the model whose frames are gym-pusht's
SIZE = 96  # frame side, pixels
SCENE_COLORS = ("block_fill", "background", "goal", "agent")  # the unmixing's colours; the block's first
MIN_SHARE = 0.05  # block shares below it are dropped (noise of the other colours' blends)
WALL_RING = 2  # frame pixels along each side that the walls (drawn last) cover
DEFAULTS = {"val_frames": 2048, "eval_tasks": 100}  # drawn scenes whose reading is scored; LogPush test tasks
BATCH = 256  # frames read at a time (the moments' arrays grow with the batch)
_MIN_GAPS = jax.jit(jax.vmap(min_gap, in_axes=(None, 0)))


def _unmixing() -> np.ndarray:
    """(4, 4): a pixel's (R, G, B, 1) to its shares of SCENE_COLORS."""
    colors = np.array([COLORS[name] for name in SCENE_COLORS], float)
    return np.linalg.inv(np.vstack([colors.T, np.ones(len(colors))]))


UNMIXING = _unmixing()
_CENTRES = (np.arange(SIZE) + 0.5) * SCREEN / SIZE  # each frame pixel's centre on gym-pusht's screen, px
_COLS, _ROWS = np.meshgrid(_CENTRES, _CENTRES)
PIXEL_POINTS = points_to_logpush(np.stack([_COLS.ravel(), _ROWS.ravel()], axis=1))  # (96 * 96, 2), m
_RING = np.ones((SIZE, SIZE), bool)
_RING[WALL_RING:-WALL_RING, WALL_RING:-WALL_RING] = False


def check_frames(frames) -> np.ndarray:
    """``frames`` as an array (N, 96, 96, 3); a ValueError names any other shape."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[1:] != (SIZE, SIZE, 3):
        raise ValueError(f"frames must have shape (N, {SIZE}, {SIZE}, 3) (or ({SIZE}, {SIZE}, 3) for one), "
                         f"got shape {frames.shape}")
    return frames


def block_shares(frames) -> np.ndarray:
    """The block's share (N, 96, 96) of each pixel of frames (N, 96, 96, 3) uint8 (module docstring)."""
    frames = check_frames(frames).astype(np.float64)
    shares = np.clip(frames @ UNMIXING[0, :3] + UNMIXING[0, 3], 0.0, 1.0)
    shares[:, _RING] = 0.0
    return np.where(shares >= MIN_SHARE, shares, 0.0)


def read_block(frames) -> np.ndarray:
    """The block's pose (N, 3): x, y (m) and angle (rad) in LogPush's frame, read off frames
    (N, 96, 96, 3) uint8 (a frame with no block pixels reads as NaN)."""
    shares = block_shares(frames).reshape(len(frames), -1)
    with np.errstate(invalid="ignore", divide="ignore"):
        weights = shares / shares.sum(axis=1, keepdims=True)
    centre = weights @ PIXEL_POINTS
    offsets = PIXEL_POINTS[None] - centre[:, None]
    spread = np.einsum("np,npi,npj->nij", weights, offsets, offsets)
    _, vectors = np.linalg.eigh(np.nan_to_num(spread))
    axis = vectors[:, :, -1]  # the largest moment's axis: the block's own y axis, up to its sign
    along = np.einsum("npi,ni->np", offsets, axis)
    axis = np.where(((weights * along ** 3).sum(axis=1) > 0)[:, None], -axis, axis)  # the stem on -y
    return np.column_stack([centre, np.arctan2(-axis[:, 0], axis[:, 1])])


def read_pusher(frames) -> np.ndarray:
    """The pusher's centre (N, 2), m in LogPush's frame, read off gym-pusht-style frames
    (N, 96, 96, 3) uint8 by its colour (``pusher_from_frames``)."""
    frames = np.ascontiguousarray(check_frames(frames), np.uint8)
    image = pusher_from_frames(torch.from_numpy(frames), 1.0, "gym_pixels").numpy()
    image = image.astype(np.float64)  # x right, y up, in [-1, 1]
    return points_to_logpush(np.column_stack([(image[:, 0] + 1.0) * SCREEN / 2, (1.0 - image[:, 1]) * SCREEN / 2]))


def read_state(frames) -> np.ndarray:
    """LogPush's state observation (N, 6) float32 (pusher x, y, block x, y, cos, sin; m) read
    off frames (N, 96, 96, 3) uint8, BATCH at a time."""
    frames = check_frames(frames)
    states = []
    for i in range(0, len(frames), BATCH):
        chunk = frames[i:i + BATCH]
        block = read_block(chunk)
        states.append(np.column_stack([read_pusher(chunk), block[:, :2], np.cos(block[:, 2]), np.sin(block[:, 2])]))
    return np.concatenate(states).astype(np.float32) if states else np.zeros((0, 6), np.float32)


def reading_errors(read, q) -> dict:
    """Errors of states read (N, 6) against configurations ``q`` (N, 5): block position and
    pusher position (px of gym-pusht's screen), block angle (deg); mean, 95th percentile, worst."""
    diff = np.arctan2(read[:, 5], read[:, 4]) - q[:, 4]
    errors = {"block_px": np.hypot(*(read[:, 2:4] - q[:, 2:4]).T) * SCALE,
              "angle_deg": np.degrees(np.abs(np.arctan2(np.sin(diff), np.cos(diff)))),
              "pusher_px": np.hypot(*(read[:, :2] - q[:, :2]).T) * SCALE}
    row = {"n": len(q)}
    for name, values in errors.items():
        row.update({f"{name}_mean": float(values.mean()), f"{name}_p95": float(np.percentile(values, 95)),
                    f"{name}_max": float(values.max())})
    return row


def pusher_gaps(params, q) -> np.ndarray:
    """The signed distance (N,), m, between the pusher's disk and the block of configurations
    ``q`` (N, 5) (negative: they overlap): ``functional.min_gap`` over the rows."""
    return np.asarray(_MIN_GAPS(params, jnp.asarray(q)))


def sample_scenes(params, n: int, rng: np.random.Generator, near_goal: float = 0.5, touch: float = 0.5) -> np.ndarray:
    """Configurations (n, 5), m and rad, to score a reader on: the block near the goal
    (position ~ N(0, 3 cm), angle ~ N(goal, 0.3 rad)) with probability ``near_goal``, else
    uniform over 25 cm of the centre at any angle; the pusher within 15 cm of the block and
    at most 2 cm from it with probability ``touch``, else anywhere in its bound; never
    overlapping the block."""
    q = np.zeros((n, 5))
    near = rng.random(n) < near_goal
    q[:, 2:4] = np.where(near[:, None], rng.normal(0.0, 0.03, (n, 2)), rng.uniform(-0.25, 0.25, (n, 2)))
    q[:, 4] = np.where(near, GOAL_ANGLE + rng.normal(0.0, 0.3, n), rng.uniform(-math.pi, math.pi, n))
    close = rng.random(n) < touch
    todo = np.ones(n, bool)
    bound = params.pusher_bound
    while todo.any():
        k = int(todo.sum())
        around = q[todo, 2:4] + rng.uniform(-0.15, 0.15, (k, 2))
        q[todo, :2] = np.clip(np.where(close[todo, None], around, rng.uniform(-bound, bound, (k, 2))), -bound, bound)
        gaps = pusher_gaps(params, q)
        todo &= ~((gaps > 0) & (~close | (gaps < 0.02)))
    return q


class ReaderAgent:
    """A reader of the state and the state policy it feeds, as a batched controller on
    gym-pusht-style frames: ``act(frames)`` on one frame (96, 96, 3) or a batch (N, 96, 96, 3).
    ``read``: frames (N, 96, 96, 3) uint8 to states (N, 6) (NaN where no block shows); the
    colour moments' ``read_state`` by default."""

    batched = True
    obs_type = "gym_pixels"

    def __init__(self, policy, read=None):
        self.policy, self.env_id, self.rho = policy, policy.env_id, policy.rho
        self.read = read_state if read is None else read

    def reset(self) -> None:
        self.policy.reset()

    def act(self, frames) -> np.ndarray:
        """Actions (N, 2) (or (2,) for one frame); a frame that shows no block pixels gets the
        zero action (the pusher holds still) instead of a policy's answer to NaN."""
        frames = np.asarray(frames, np.uint8)
        single = frames.ndim == 3
        states = self.read(check_frames(frames[None] if single else frames))
        seen = np.all(np.isfinite(states), axis=1)
        action = np.zeros((len(states), 2))
        if seen.any():
            action[seen] = np.asarray(self.policy.act(states[seen]), float)
        return action[0] if single else action


def check_settings(**settings) -> dict:
    unknown = sorted(set(settings) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown pose reader setting(s) {unknown}; known: {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **settings}
    for key in DEFAULTS:
        if isinstance(s[key], bool) or int(s[key]) != s[key] or s[key] < (1 if key == "val_frames" else 0):
            raise ValueError(f"{key} must be a whole number >= {1 if key == 'val_frames' else 0}, got {s[key]!r}")
    return s


def assemble_reader(policy, state_policy, out, seed: int = 0, progress: bool = True, **settings) -> dict:
    """Store the pose reader ahead of the state policy ``policy``, loaded from ``state_policy``
    (copied into ``out/state_policy``; a policy on pusht_gym's state), in ``out``: its reading
    errors on ``val_frames`` scenes drawn with ``seed`` and its success on ``eval_tasks``
    LogPush test tasks (frames in gym-pusht's style) go into run.json, whose dict it returns."""
    s = check_settings(**settings)
    start = time.perf_counter()
    store_policy(policy, state_policy, out)
    params = preset(PRESET)
    q = sample_scenes(params, s["val_frames"], np.random.default_rng(int(seed)))
    read = read_state(draw_scenes(params, q))
    summary = {"algo": "pose_reader", "env_id": policy.env_id, "preset": PRESET, "rho": float(policy.rho),
               "obs_type": "gym_pixels", "reader": "colour moments (no training)", "state_policy": Path(state_policy).name,
               "seed": int(seed), "settings": s, "samples": 0, "validation": reading_errors(read, q),
               "wall_time_s": time.perf_counter() - start}
    return score_on_tests(ReaderAgent(policy), out, summary, s["eval_tasks"], progress)


def draw_scenes(params, q) -> np.ndarray:
    """gym-pusht-style frames (N, 96, 96, 3) uint8 of configurations ``q`` (N, 5) with the goal."""
    return render_gym_frames(params, q, np.array([0.0, 0.0, GOAL_ANGLE]))


def store_policy(policy, state_policy, out) -> None:
    """Copy the stored state policy ``state_policy`` (loaded as ``policy``; on pusht_gym's state,
    else a ValueError names it) into ``out/state_policy``."""
    source, out = Path(state_policy), Path(out)
    if getattr(policy, "obs_type", "state") != "state" or "PushTGym" not in policy.env_id:
        raise ValueError(f"--state-policy must be a stored policy on pusht_gym's state, got {str(source)!r} "
                         f"({policy.env_id}, obs_type {getattr(policy, 'obs_type', 'state')!r})")
    out.mkdir(parents=True, exist_ok=True)
    if (out / POLICY_DIR).exists():
        shutil.rmtree(out / POLICY_DIR)
    shutil.copytree(source, out / POLICY_DIR, ignore=shutil.ignore_patterns("checkpoint*", "*.tmp", "*.png", "*.gif"))


def score_on_tests(agent, out, summary: dict, eval_tasks: int, progress: bool) -> dict:
    """Write ``summary`` to ``out/run.json``, then with the agent's success on ``eval_tasks``
    LogPush test tasks (frames in gym-pusht's style; none for 0); returns it."""
    out = Path(out)
    (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
    if eval_tasks:
        from ..imitation.bc import evaluate_loaded

        result = evaluate_loaded(agent, out, eval_tasks, progress=progress)
        summary["test_success"], summary["test_success_ci95"] = result["success_rate"], result["success_rate_ci95"]
        (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
    return summary
