"""The push-T data engine: demonstrations in Diffusion Policy's layout, what they cost, and
whether they replay in gym-pusht.

    python benchmarks/data_engine.py [--teacher-episodes 10000] [--frame-episodes 1000]
                                     [--gym-episodes 64] [--replays 50] [--out docs/data_engine]

1. LogPush's source: the stored SHAC actor ``pusht_gym_shac/seed_0`` (its chosen iterate)
   labels ``--teacher-episodes`` batched rollouts in ``pusht_gym`` (``logpush demos
   --expert``), then ``logpush export-pusht`` writes them without frames (the keypoint
   version), and the first ``--frame-episodes`` with frames.
2. gym-pusht's source: the batched iLQR MPC (precision cost) executed in gym-pusht itself,
   ``--gym-episodes`` episodes from seed 2,000,000 (``logpush demos --world gym-pusht``).
3. The replay check: ``--replays`` episodes of each export replayed in gym-pusht from their
   first state (the largest position or T-end arc error over the episode, px).

Prints a table and writes ``data_engine.csv`` and ``data_engine.json`` into ``--out``.
``--replay ZARR`` instead replays every episode of a stored export (``replay.json``).
"""
from __future__ import annotations

import argparse
import csv
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import zarr

import logpush_env  # noqa: F401
from agents.imitation.gym_demos import export_logpush, record_in_gym
from agents.imitation.pusht_zarr import episode_slices, read_pusht_zarr, replay_error, replay_in_gym
from agents.evaluation.runs import stored_path
from agents.teaching.teacher import teacher_demos

TEACHER = "models/pusht_gym_shac/seed_0"
PRECISION = {"w_position": 30, "w_angle": 30}


def replays(path, n: int | None) -> list:
    """The replay errors (px) of the first ``n`` (None: all) episodes of a push-T zarr."""
    data = read_pusht_zarr(path)
    parts = episode_slices(data["meta/episode_ends"])[:n]
    return [replay_error(data["data/state"][p], replay_in_gym(data["data/state"][p], data["data/action"][p]))
            for p in parts]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--teacher-episodes", type=int, default=10_000)
    parser.add_argument("--frame-episodes", type=int, default=1_000)
    parser.add_argument("--gym-episodes", type=int, default=64)
    parser.add_argument("--replays", type=int, default=50)
    parser.add_argument("--out", default="docs/data_engine")
    parser.add_argument("--replay", default=None, help="only the replay check of every episode of this push-T zarr")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.replay is not None:
        tick = time.perf_counter()
        errors = replays(args.replay, None)
        result = {"zarr": stored_path(args.replay), "attrs": dict(zarr.open_group(args.replay, mode="r").attrs),
                  "episodes": len(errors), "replay_median_px": float(np.median(errors)),
                  "replay_max_px": float(np.max(errors)), "within_1e-3_px": int(np.sum(np.array(errors) < 1e-3)),
                  "wall_s": time.perf_counter() - tick}
        (out / "replay.json").write_text(json.dumps(result, indent=2))
        print(json.dumps(result, indent=2))
        return
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        tick = time.perf_counter()
        demos = teacher_demos(TEACHER, args.teacher_episodes, scratch / "teacher", images=False, progress=False)
        wall = time.perf_counter() - tick
        rows.append({"step": f"SHAC teacher in LogPush's pusht_gym, {args.teacher_episodes} episodes",
                     "episodes": demos["episodes"], "success_rate": demos["success_rate"], "wall_s": wall,
                     "episodes_per_s": demos["episodes"] / wall})
        keypoints = export_logpush(scratch / "teacher", scratch / "keypoints", images=False, progress=False)
        rows.append({"step": "export-pusht without frames (keypoint version)", "episodes": keypoints["kept"],
                     "steps": keypoints["steps_kept"], "wall_s": keypoints["wall_time_s"],
                     "episodes_per_s": keypoints["episodes_per_s"], "disk_mb": keypoints["disk_bytes"] / 1e6})
        teacher_demos(TEACHER, args.frame_episodes, scratch / "teacher_frames", images=False, progress=False)
        frames = export_logpush(scratch / "teacher_frames", scratch / "frames", images=True, progress=False)
        rows.append({"step": f"export-pusht with frames (float32, Blosc zstd), {args.frame_episodes} episodes",
                     "episodes": frames["kept"], "steps": frames["steps_kept"], "wall_s": frames["wall_time_s"],
                     "episodes_per_s": frames["episodes_per_s"], "disk_mb": frames["disk_bytes"] / 1e6,
                     "raw_mb": frames["steps_kept"] * 96 * 96 * 3 * 4 / 1e6})
        gym = record_in_gym(args.gym_episodes, scratch / "gym", batch=min(args.gym_episodes, 64), first_seed=2_000_000,
                            planner_options=PRECISION, progress=False)
        rows.append({"step": f"iLQR MPC in gym-pusht itself, {args.gym_episodes} episodes, with frames",
                     "episodes": gym["episodes"], "success_rate": gym["success_rate"], "steps": gym["steps_kept"],
                     "wall_s": gym["wall_time_s"], "episodes_per_s": gym["episodes_per_s"],
                     "disk_mb": gym["disk_bytes"] / 1e6})
        for name, path in (("recorded in gym-pusht", scratch / "gym" / "pusht.zarr"),
                           ("made in LogPush", scratch / "keypoints" / "pusht.zarr")):
            errors = replays(path, args.replays)
            rows.append({"step": f"replay in gym-pusht of {len(errors)} episodes {name}: largest error px "
                                 "(median, max over episodes)",
                         "episodes": len(errors), "replay_median_px": float(np.median(errors)),
                         "replay_max_px": float(np.max(errors))})
    keys = ("step", "episodes", "success_rate", "steps", "wall_s", "episodes_per_s", "disk_mb", "raw_mb",
            "replay_median_px", "replay_max_px")
    with (out / "data_engine.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    (out / "data_engine.json").write_text(json.dumps({"rows": rows, "teacher": TEACHER, "planner_options": PRECISION},
                                                     indent=2))
    print("| " + " | ".join(keys) + " |\n|" + "---|" * len(keys))
    for row in rows:
        print("| " + " | ".join(f"{row[k]:.4g}" if isinstance(row.get(k), float) else str(row.get(k, "-"))
                                for k in keys) + " |")


if __name__ == "__main__":
    main()
