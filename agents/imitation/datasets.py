"""Demonstration datasets in Diffusion Policy's zarr replay-buffer layout.

A dataset is a zarr group (zarr format 2, written with zarr 3's API; zarr 2 and 3 read
it, and Diffusion Policy's ``ReplayBuffer`` reads this layout) holding the steps of all
its episodes back to back:

- ``data/state`` (T, 5) float64: pusher x, y (m), block x, y (m, its area centroid),
  block angle (rad; the preset's fixed angle when the block does not turn), before the step;
- ``data/action`` (T, 2) float64: the env action in [-1, 1]^2 (the pusher's commanded
  displacement over ``u_max``);
- ``data/target`` (T, 2) float64: the commanded pusher position (m), gym-pusht's kind of action;
- ``data/keypoint`` (T, k, 2) float64: the corners of the block's boxes in the world (m),
  4 per box counterclockwise, bar then stem (k = 8 for the T, 4 for the box);
- ``data/img`` (T, 96, 96, 3) uint8: the frame of the state (optional);
- ``meta/episode_ends`` (E,) int64: cumulative end indices (episode i is
  ``episode_ends[i-1]:episode_ends[i]``);
- ``meta/seed`` (E,) int64, ``meta/goal`` (E, 3) (x, y m, theta rad),
  ``meta/final_state`` (E, 5) (the state after the last action), ``meta/success`` (E,) bool,
  ``meta/planning_time_s`` (E,) float64.

The root's attributes name the env id, preset, rho (N m) and how the data were made.
docs/datasets.md maps the fields onto gym-pusht's pixel units.
"""
from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np

from logpush_env import functional as F
from logpush_env.coverage import box_corners

IMAGE_SIZE = 96
FORMAT = "logpush-replay-buffer-1"
STEP_FIELDS = ("state", "action", "target", "keypoint", "img")
EPISODE_FIELDS = ("seed", "goal", "final_state", "success", "planning_time_s")
IMAGE_CHUNK = 100  # frames per zarr chunk


def full_state(params, qs) -> np.ndarray:
    """Configurations (T, nq) to dataset states (T, 5): the angle appended without rotation."""
    qs = np.asarray(qs, np.float64)
    if params.rotation:
        return qs
    return np.concatenate([qs, np.full((len(qs), 1), params.fixed_angle)], axis=1)


def config_of(params, states) -> np.ndarray:
    """Dataset states (T, 5) back to configurations (T, nq)."""
    states = np.asarray(states, np.float64)
    return states if params.rotation else states[:, :4]


def keypoints(params, states) -> np.ndarray:
    """Box corners in the world (T, 4 * n_boxes, 2), m, of dataset states (T, 5)."""
    corners = box_corners(params.boxes).reshape(-1, 2)
    c, s = np.cos(states[:, 4]), np.sin(states[:, 4])
    x = states[:, None, 2] + c[:, None] * corners[:, 0] - s[:, None] * corners[:, 1]
    y = states[:, None, 3] + s[:, None] * corners[:, 0] + c[:, None] * corners[:, 1]
    return np.stack([x, y], axis=-1)


_command = jax.jit(jax.vmap(F.command, in_axes=(None, 0, 0)))


def targets(params, qs, actions) -> np.ndarray:
    """Commanded pusher positions (T, 2), m: the pusher plus the env's own command of each action."""
    qs, actions = np.asarray(qs, np.float64), np.asarray(actions, np.float64)
    return qs[:, :2] + np.asarray(_command(params, qs, actions))


def render_frames(params, qs, goal, size: int = IMAGE_SIZE) -> np.ndarray:
    """Frames (T, size, size, 3) uint8 of configurations (T, nq) with the goal (3,)."""
    try:
        from logpush_env.raster import render_frames as raster
    except ImportError:  # the matplotlib renderer of the env's pixel observation
        from logpush_env.rendering import Renderer, block_pose

        renderer = Renderer(size)
        return np.stack([renderer.render(params, block_pose(params, q), q[:2], goal) for q in qs])
    return np.asarray(raster(params, np.asarray(qs), np.asarray(goal), size=size))


def episode_arrays(params, qs, actions, goal, images: bool = True) -> dict:
    """The per-step fields of one episode from its configurations (T + 1, nq), actions
    (T, 2) and goal (3,): states before each action, actions, targets, keypoints and,
    with ``images``, frames."""
    qs, actions = np.asarray(qs, np.float64), np.asarray(actions, np.float64)
    if qs.ndim != 2 or actions.shape != (len(qs) - 1, 2) or len(actions) < 1:
        raise ValueError(f"need configurations (T + 1, nq) and actions (T, 2), T >= 1; "
                         f"got {qs.shape} and {actions.shape}")
    states = full_state(params, qs[:-1])
    out = {"state": states, "action": actions, "target": targets(params, qs[:-1], actions),
           "keypoint": keypoints(params, states)}
    if images:
        out["img"] = render_frames(params, qs[:-1], goal)
    return out


class ReplayData(NamedTuple):
    """A dataset read back: ``data`` (field -> (T, ...) array), ``meta`` (field -> (E, ...)
    array, with ``episode_ends``) and ``attrs`` (the root attributes)."""

    data: dict
    meta: dict
    attrs: dict

    @property
    def n_episodes(self) -> int:
        return len(self.meta["episode_ends"])

    def first(self, n: int) -> "ReplayData":
        """The first ``n`` episodes (1 <= n <= n_episodes; a ValueError names another n)."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= self.n_episodes:
            raise ValueError(f"episodes must be an integer in [1, {self.n_episodes}] (the dataset's), got {n!r}")
        steps = int(self.meta["episode_ends"][n - 1])
        attrs = {**self.attrs, "n_episodes": int(n), "n_steps": steps, "first_of": self.n_episodes}
        return ReplayData({k: v[:steps] for k, v in self.data.items()}, {k: v[:n] for k, v in self.meta.items()}, attrs)

    def episode(self, i: int) -> dict:
        """The step fields of episode ``i`` (0-based)."""
        if not (isinstance(i, (int, np.integer)) and 0 <= i < self.n_episodes):
            raise ValueError(f"episode index must be an integer in [0, {self.n_episodes}), got {i!r}")
        ends = self.meta["episode_ends"]
        start = int(ends[i - 1]) if i > 0 else 0
        return {k: v[start : int(ends[i])] for k, v in self.data.items()}


class ZarrWriter:
    """Appends episodes to a new zarr replay buffer at ``path`` (overwritten)."""

    def __init__(self, path, attrs: dict, images: bool):
        import zarr

        self.path = Path(path)
        self.root = zarr.open_group(str(self.path), mode="w", zarr_format=2)
        self.root.attrs.update({"format": FORMAT, **attrs})
        self.images = images
        self.data = self.root.require_group("data")
        self.meta = self.root.require_group("meta")
        self.n_episodes, self.n_steps = 0, 0
        self._ends, self._episode = [], {k: [] for k in EPISODE_FIELDS}

    def append(self, steps: dict, **episode) -> None:
        """One episode: ``steps`` (field -> (T, ...) array, the fields of STEP_FIELDS, img
        only with images) and its EPISODE_FIELDS as keywords."""
        fields = [k for k in STEP_FIELDS if k != "img" or self.images]
        if sorted(steps) != sorted(fields) or sorted(episode) != sorted(EPISODE_FIELDS):
            raise ValueError(f"an episode needs step fields {fields} and episode fields {list(EPISODE_FIELDS)}, "
                             f"got {sorted(steps)} and {sorted(episode)}")
        length = len(steps["action"])
        for name in fields:
            value = np.asarray(steps[name])
            if len(value) != length:
                raise ValueError(f"field {name!r} has {len(value)} steps, the actions {length}")
            if self.n_episodes == 0:
                chunks = (IMAGE_CHUNK,) + value.shape[1:] if name == "img" else (max(length, 1024),) + value.shape[1:]
                self.data.create_array(name, shape=(0,) + value.shape[1:], dtype=value.dtype, chunks=chunks)
            self.data[name].append(value)
        self.n_episodes += 1
        self.n_steps += length
        self._ends.append(self.n_steps)
        for name in EPISODE_FIELDS:
            self._episode[name].append(episode[name])

    def close(self) -> Path:
        """Write the meta arrays; returns the path."""
        self.meta.create_array("episode_ends", data=np.asarray(self._ends, np.int64).reshape(-1), overwrite=True)
        dtypes = {"seed": np.int64, "goal": np.float64, "final_state": np.float64, "success": bool,
                  "planning_time_s": np.float64}
        shapes = {"goal": (-1, 3), "final_state": (-1, 5)}
        for name in EPISODE_FIELDS:
            value = np.asarray(self._episode[name], dtypes[name]).reshape(shapes.get(name, (-1,)))
            self.meta.create_array(name, data=value, overwrite=True)
        self.root.attrs["n_episodes"] = self.n_episodes
        self.root.attrs["n_steps"] = self.n_steps
        return self.path


def replay_path(dataset) -> Path:
    """The replay buffer of ``dataset``: a ``.zarr`` itself, or the ``demos.zarr`` of a
    ``logpush demos`` output directory."""
    path = Path(dataset)
    return path / "demos.zarr" if (path / "demos.zarr").exists() else path


def read_zarr(path, images: bool = True) -> ReplayData:
    """Read a replay buffer written by ``ZarrWriter`` (or any with ``data/`` and
    ``meta/episode_ends``) into numpy arrays; ``images=False`` skips ``data/img``."""
    import zarr

    path = Path(path)
    if not path.exists():
        raise ValueError(f"no dataset at {str(path)!r}")
    try:
        root = zarr.open_group(str(path), mode="r")
    except (FileNotFoundError, zarr.errors.GroupNotFoundError) as error:
        raise ValueError(f"{str(path)!r} is not a dataset: expected a `logpush demos` output folder (with "
                         f"demos.zarr) or a zarr replay buffer ({error.__class__.__name__})") from None
    if "data" not in root or "meta" not in root or "episode_ends" not in root["meta"]:
        raise ValueError(f"{str(path)!r} is not a replay buffer: it needs data/ and meta/episode_ends")
    data = {k: np.asarray(a[:]) for k, a in root["data"].arrays() if images or k != "img"}
    meta = {k: np.asarray(a[:]) for k, a in root["meta"].arrays()}
    return ReplayData(data, meta, dict(root.attrs))


def replay(dataset: ReplayData, i: int) -> np.ndarray:
    """Replay episode ``i``'s actions in the standard env (the dataset's env id and rho)
    from its first state and goal; returns the states visited (T + 1, 5), the last one
    after the last action (compare with ``data/state`` and ``meta/final_state``)."""
    import gymnasium as gym

    steps = dataset.episode(i)
    env = gym.make(dataset.attrs["env_id"], rho=dataset.attrs["rho"]).unwrapped
    params = env.params
    q0 = config_of(params, steps["state"][:1])[0]
    env.reset(options={"reset_to_state": q0, "goal": dataset.meta["goal"][i]})
    qs = [env.q]
    for action in steps["action"]:
        env.step(action)
        qs.append(env.q)
    return full_state(params, np.array(qs))
