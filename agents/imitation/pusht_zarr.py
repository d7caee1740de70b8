"""Demonstrations in Diffusion Policy's own push-T layout, the layout of its human data
``pusht_cchi_v7_replay.zarr`` (and of LeRobot's ``lerobot/pusht``), all in gym-pusht's
pixels, so that every push-T code base reads them unchanged:

- ``data/action`` (N, 2) float32: the agent's absolute PD target (px), what gym-pusht steps with;
- ``data/img`` (N, 96, 96, 3) float32, 0-255: the frame of the state before the action;
- ``data/keypoint`` (N, 9, 2) float32: the block's 9 keypoints (px) as Diffusion Policy's
  ``PymunkKeypointManager`` places them (``BLOCK_KEYPOINTS_PX`` through the block pose);
- ``data/n_contacts`` (N, 1) float32: contact points per physics substep during the step;
- ``data/state`` (N, 5) float32: agent x, y, block x, y (its body origin), angle mod 2 pi (px, rad);
- ``meta/episode_ends`` (E,) int64: cumulative end indices.

Frames are compressed (Blosc zstd; a float32 frame is 110 KB raw).  ``replay_in_gym``
replays an episode's actions in gym-pusht from its first state, the check Diffusion
Policy's own repo makes of its data.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

# Diffusion Policy's block keypoint map (block frame, px): what its
# ``PymunkKeypointManager.create_from_pusht_env(env, n_block_kps=9, seed=0)`` returns for the
# block, read off that function's output (it draws the T with pygame at angle 0, samples 9
# of the drawn pixels by farthest-point sampling from a seeded start and shifts each by
# U(0, 1) px).  Diffusion Policy's push-T keypoint env and its data use this map.
BLOCK_KEYPOINTS_PX = np.array([
    [9.269786713764, 90.040973523936], [-60.983472364471, -1.1867297608], [60.912755577278, -1.393364224233],
    [-0.270503439016, 25.543624991465], [-14.064927576212, 122.815853554122], [39.00273850017, 32.857404276588],
    [-39.966414424695, 32.72965544643], [-16.824344379397, 62.86317892235], [23.541461220249, -1.700288109463],
])
LAYOUT = {  # key -> (shape of one step, dtype)
    "data/action": ((2,), np.float32), "data/img": ((96, 96, 3), np.float32), "data/keypoint": ((9, 2), np.float32),
    "data/n_contacts": ((1,), np.float32), "data/state": ((5,), np.float32), "meta/episode_ends": ((), np.int64),
}
FRAME_CHUNK = 128  # frames per zarr chunk


def block_keypoints(states_px) -> np.ndarray:
    """The 9 keypoints (T, 9, 2), px, of gym-pusht states (T, 5): R(angle) k + (block x, y)."""
    states_px = np.asarray(states_px, np.float64)
    c, s = np.cos(states_px[:, 4]), np.sin(states_px[:, 4])
    k = BLOCK_KEYPOINTS_PX
    x = states_px[:, None, 2] + c[:, None] * k[:, 0] - s[:, None] * k[:, 1]
    y = states_px[:, None, 3] + s[:, None] * k[:, 0] + c[:, None] * k[:, 1]
    return np.stack([x, y], axis=-1)


class PushTZarrWriter:
    """Appends episodes to a new zarr (format 2) in ``LAYOUT`` at ``path`` (overwritten);
    ``images=False`` leaves out ``data/img`` (the keypoint version).  ``attrs``: the root's
    attributes (where the data came from)."""

    def __init__(self, path, images: bool = True, attrs: dict | None = None):
        import zarr
        from numcodecs import Blosc

        self.path, self.images = Path(path), images
        self.root = zarr.open_group(str(self.path), mode="w", zarr_format=2)
        self.root.attrs.update(dict(attrs or {}))
        self.data = self.root.require_group("data")
        self.root.require_group("meta")
        compressor = Blosc(cname="zstd", clevel=5, shuffle=Blosc.BITSHUFFLE)
        for key, (shape, dtype) in LAYOUT.items():
            name = key.split("/")[1]
            if key.startswith("data/") and (images or name != "img"):
                chunks = (FRAME_CHUNK if name == "img" else 4096,) + shape
                self.data.create_array(name, shape=(0,) + shape, dtype=dtype, chunks=chunks, compressors=compressor)
        self.ends = []

    def append(self, states_px, actions_px, n_contacts, frames=None) -> None:
        """One episode: states (T, 5) px/rad before each step, actions (T, 2) px, n_contacts
        (T,), frames (T, 96, 96, 3) 0-255 (with images)."""
        states_px = np.asarray(states_px, np.float64)
        steps = len(states_px)
        arrays = {"state": states_px, "action": actions_px, "n_contacts": np.reshape(n_contacts, (-1, 1)),
                  "keypoint": block_keypoints(states_px)}
        if self.images:
            if frames is None:
                raise ValueError("this export holds frames: pass each step's frame")
            arrays["img"] = frames
        for name, value in arrays.items():
            shape, dtype = LAYOUT[f"data/{name}"]
            value = np.asarray(value, dtype)
            if value.shape != (steps,) + shape:
                raise ValueError(f"{name} must have shape {(steps,) + shape}, got {value.shape}")
            self.data[name].append(value)
        self.ends.append((self.ends[-1] if self.ends else 0) + steps)

    def close(self) -> Path:
        self.root["meta"].create_array("episode_ends", data=np.asarray(self.ends, np.int64), overwrite=True)
        return self.path


def read_pusht_zarr(path, images: bool = False) -> dict:
    """``key -> array`` of a push-T zarr (``LAYOUT``'s keys; ``data/img`` only with ``images``)."""
    import zarr

    root = zarr.open_group(str(path), mode="r")
    return {f"{group}/{name}": np.asarray(array[:]) for group in ("data", "meta")
            for name, array in root[group].arrays() if images or name != "img"}


def episode_slices(episode_ends) -> list:
    """The step slice of every episode."""
    starts = np.concatenate([[0], episode_ends[:-1]])
    return [slice(int(a), int(b)) for a, b in zip(starts, episode_ends)]


def replay_in_gym(states_px, actions_px, world=None) -> np.ndarray:
    """Replay one episode's actions in gym-pusht from its first state: the states (T, 5) it
    visits before each action (the first one placed), to set beside the stored ``states_px``."""
    from logpush_env.gym_pusht import _make_world, place

    world = world or _make_world("state")
    world.reset(seed=0)
    place(world, states_px[0])
    visited = [world.get_obs()]
    for action in np.asarray(actions_px, np.float64)[:-1]:
        visited.append(world.step(action)[0])
    return np.array(visited)


def replay_error(stored, replayed) -> float:
    """The largest distance (px) between stored and replayed states: agent and block
    positions, and the angle's arc at the block's far end (its 120 px)."""
    stored, replayed = np.asarray(stored, np.float64), np.asarray(replayed, np.float64)
    positions = np.abs(stored[:, :4] - replayed[:, :4]).max(initial=0.0)
    turn = np.angle(np.exp(1j * (stored[:, 4] - replayed[:, 4])))
    return float(max(positions, 120.0 * np.abs(turn).max(initial=0.0)))
