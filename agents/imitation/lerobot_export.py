"""Planner demonstrations as a LeRobotDataset: ``logpush export-lerobot DATASET ROOT``.

Writes a zarr replay buffer (``agents.imitation.datasets``) through the ``lerobot`` package's own
API (``LeRobotDataset.create``, ``add_frame``, ``save_episode``; an optional extra,
imported only here), without videos: frames are PNG images inside the parquet files.
The result loads offline with ``LeRobotDataset(repo_id, root=ROOT)``; tested with lerobot
0.3.2 (dataset format v2.1) and 0.4.4 (v3.0).

Features per frame (float32, as LeRobot's own push-T data; SI units, unlike its pixels):

- ``observation.state`` (2,): pusher x, y, m (LeRobot push-T's name for the agent position);
- ``observation.image`` (96, 96, 3) image: the frame (only when the zarr has ``data/img``);
- ``action`` (2,): the env action in [-1, 1]^2 (pusher displacement over ``u_max``),
  what this project's env steps with;
- ``target`` (2,): the commanded pusher position, m (gym-pusht's kind of action);
- ``block_pose`` (3,): block x, y (m, area centroid), angle (rad);
- ``keypoints`` (k, 2): the block's box corners in the world, m;
- ``goal`` (3,): the episode's goal pose x, y (m), theta (rad);
- ``next.done`` (1,) bool: the episode's last frame; ``next.success`` (1,) bool: the last
  frame of a successful episode (the env ends an episode at success).

Keys outside ``observation.*`` and ``action`` are not fed to LeRobot's policies.
"""
from __future__ import annotations

import inspect
import shutil
from pathlib import Path

import numpy as np

from .datasets import ReplayData, read_zarr, replay_path

INSTALL = 'pip install -e ".[lerobot]"'
DEFAULT_TASK = "Push the block onto its goal pose."


def lerobot_dataset_class():
    """LeRobot's ``LeRobotDataset`` class; an ImportError saying why and how to install
    when ``lerobot`` cannot be imported."""
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except Exception as exc:  # a torchvision built for another torch fails with RuntimeError
        raise ImportError(
            f"the LeRobotDataset writer needs the lerobot package (>= 0.3.2), which cannot be imported here "
            f"({type(exc).__name__}: {exc}); install it with `{INSTALL}`, with a torchvision build that "
            f"matches the installed torch (lerobot's dataset code imports torchvision)") from exc
    return LeRobotDataset


def features(data: ReplayData) -> dict:
    """The LeRobot feature specification (name -> dtype, shape, names) of a replay buffer."""
    k = data.data["keypoint"].shape[1]
    out = {
        "observation.state": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
        "action": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
        "target": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
        "block_pose": {"dtype": "float32", "shape": (3,), "names": ["x", "y", "angle"]},
        "keypoints": {"dtype": "float32", "shape": (k, 2), "names": None},
        "goal": {"dtype": "float32", "shape": (3,), "names": ["x", "y", "theta"]},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
    }
    if "img" in data.data:
        out["observation.image"] = {"dtype": "image", "shape": tuple(data.data["img"].shape[1:]),
                                    "names": ["height", "width", "channel"]}
    return out


def episode_frames(data: ReplayData, i: int) -> list[dict]:
    """The LeRobot frames (feature -> array) of episode ``i`` of a replay buffer."""
    steps = data.episode(i)
    n = len(steps["action"])
    f32 = np.float32
    last = np.arange(n) == n - 1
    goal = np.asarray(data.meta["goal"][i], f32)
    frames = []
    for t in range(n):
        frame = {
            "observation.state": steps["state"][t, :2].astype(f32),
            "action": steps["action"][t].astype(f32),
            "target": steps["target"][t].astype(f32),
            "block_pose": steps["state"][t, 2:].astype(f32),
            "keypoints": steps["keypoint"][t].astype(f32),
            "goal": goal,
            "next.done": last[t : t + 1],
            "next.success": last[t : t + 1] & bool(data.meta["success"][i]),
        }
        if "img" in steps:
            frame["observation.image"] = steps["img"][t]
        frames.append(frame)
    return frames


def write_lerobot(dataset, root, repo_id: str = "logpush/demos", fps: int | None = None,
                  task: str = DEFAULT_TASK):
    """Write a replay buffer (a ``ReplayData``, a ``demos.zarr`` or a ``logpush demos``
    output directory) as a LeRobotDataset in the new directory ``root``; ``fps`` (frames
    per s) defaults to the env's (1 / step length, 10); ``task`` is every frame's task.
    Returns the written ``LeRobotDataset``."""
    import gymnasium as gym

    if fps is not None and (isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or fps < 1):
        raise ValueError(f"fps must be an integer >= 1, got {fps!r}")
    if not isinstance(repo_id, str) or repo_id.count("/") != 1 or not all(repo_id.split("/")):
        raise ValueError(f"repo_id must be 'owner/name', got {repo_id!r}")
    if not isinstance(task, str) or not task.strip():
        raise ValueError(f"task must be a non-empty text, got {task!r}")
    root = Path(root)
    if root.exists():
        raise ValueError(f"{str(root)!r} exists; a LeRobotDataset is written into a new directory")
    LeRobotDataset = lerobot_dataset_class()
    if isinstance(dataset, ReplayData):
        data = dataset
    else:
        data = read_zarr(replay_path(dataset))
    if data.n_episodes < 1:
        raise ValueError("the replay buffer has no episodes to write")
    if fps is None:
        fps = round(1.0 / gym.make(data.attrs["env_id"]).unwrapped.params.h)
    out = LeRobotDataset.create(repo_id, int(fps), features=features(data), root=root, use_videos=False)
    task_argument = "task" in inspect.signature(out.add_frame).parameters  # lerobot 0.3; later: in the frame
    for i in range(data.n_episodes):
        for frame in episode_frames(data, i):
            if task_argument:
                out.add_frame(frame, task=task)
            else:
                out.add_frame({**frame, "task": task})
        out.save_episode()
    if hasattr(out, "finalize"):  # lerobot >= 0.4 closes its parquet writers here
        out.finalize()
    # the frames' PNG files, already embedded in the parquet files (lerobot 0.3 keeps them;
    # its hub upload leaves them out too)
    shutil.rmtree(root / "images", ignore_errors=True)
    return out


def _run(args) -> dict:
    out = write_lerobot(args.dataset, args.root, repo_id=args.repo_id, fps=args.fps, task=args.task)
    return {"root": str(out.root), "repo_id": out.repo_id, "episodes": out.meta.total_episodes,
            "frames": out.meta.total_frames, "fps": out.fps}


def add_subcommands(subparsers) -> None:
    """Add ``export-lerobot`` to an argparse subparsers object."""
    cmd = subparsers.add_parser("export-lerobot", help="write a demonstrations zarr as a LeRobotDataset (lerobot extra)")
    cmd.add_argument("dataset", help="a `logpush demos` output directory or a .zarr replay buffer")
    cmd.add_argument("root", help="new directory for the LeRobotDataset")
    cmd.add_argument("--repo-id", default="logpush/demos", help="the dataset's 'owner/name' (logpush/demos)")
    cmd.add_argument("--fps", type=int, default=None, help="frames per second (the env's: 10)")
    cmd.add_argument("--task", default=DEFAULT_TASK, help="the task text of every frame")
    cmd.set_defaults(func=_run)
