"""Push-T demonstrations in Diffusion Policy's layout (``pusht_zarr``), from two sources:

- ``record_in_gym``: the iLQR MPC executed in gym-pusht itself.  ``batch`` gym-pusht envs
  (through the bridge) run in lockstep; before every step the batched expert
  (``planners.expert.ILQRExpert``) plans on the calibrated ``pusht_gym`` model from each
  env's mapped state, as a person watching the screen would, and each step's gym-pusht
  state, own 96 x 96 frame, target sent and contacts are recorded.  Episode k is gym-pusht's
  seed ``first_seed + k``; an episode ends at success or after ``max_steps``.
- ``export_logpush``: a LogPush dataset (``logpush demos``, planner or teacher, e.g. at
  vector speed in ``pusht_gym``) mapped into gym-pusht's frame: states by the frame map,
  actions as the targets that the bridge's adapter would send (the agent's velocity carried
  through gym-pusht's PD law), frames drawn in gym-pusht's style (``gym_raster``) and
  ``n_contacts`` 1 where the pusher is within 1 mm of the T (LogPush's datasets keep no
  contact count).

Only successful episodes are kept, as in ``logpush demos``; the summary counts the rest.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from logpush_env.gym_frame import SCALE, points_to_gym, state_to_gym

from ..checkpoints import write_text
from ..evaluation.episodes import check_counts
from ..evaluation.runs import stored_path
from .pusht_zarr import PushTZarrWriter

ZARR_NAME = "pusht.zarr"
FRAME_BATCH = 1024  # frames drawn per call
SUMMARY_NAME = "pusht.json"


def record_in_gym(episodes: int, out, batch: int = 32, first_seed: int = 0, max_steps: int = 300,
                  images: bool = True, planner_options=None, progress: bool = True, failures: bool = False) -> dict:
    """``episodes`` episodes of the batched iLQR MPC in gym-pusht into ``out/pusht.zarr``
    (module docstring; ``failures``: keep the failed episodes too); returns the summary,
    also written to ``out/pusht.json``."""
    import gymnasium as gym

    from logpush_env.registration import GYM_PUSHT_ID
    from planners.expert import ILQRExpert

    check_counts(episodes, batch, first_seed)
    options = dict(planner_options or {})
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    attrs = {"source": "iLQR MPC in gym-pusht", "model": "pusht_gym", "planner_options": options,
             "first_seed": int(first_seed), "max_steps": int(max_steps), "failures_kept": bool(failures)}
    writer = PushTZarrWriter(out / ZARR_NAME, images, attrs)
    expert = ILQRExpert("pusht_gym", **options)
    start, kept, lengths, steps_total, n_success = time.perf_counter(), 0, [], 0, 0
    seeds = list(range(int(first_seed), int(first_seed) + int(episodes)))
    for k in tqdm(range(0, len(seeds), batch), desc="gym-pusht MPC", unit="batch", disable=not progress):
        chunk = seeds[k : k + batch]
        envs = [gym.make(GYM_PUSHT_ID, model="pusht_gym", max_episode_steps=max_steps).unwrapped for _ in chunk]
        for env, seed in zip(envs, chunk):
            env.reset(seed=seed)
        expert.reset()
        record = [{"state": [], "action": [], "n_contacts": [], "img": []} for _ in chunk]
        live, success = np.ones(len(chunk), bool), np.zeros(len(chunk), bool)
        for _ in range(max_steps):
            q = np.array([env.q for env in envs])
            actions = expert.act_on_states(q, np.array([env.goal for env in envs]))
            for i, env in enumerate(envs):
                if not live[i]:
                    continue
                world = env.world
                record[i]["state"].append(world.get_obs())
                if images:
                    record[i]["img"].append(world._render())
                _, _, terminated, _, _ = env.step(actions[i])
                record[i]["action"].append(env.last_target)
                record[i]["n_contacts"].append(np.ceil(world.n_contact_points / env.substeps))
                if terminated:
                    live[i], success[i] = False, True
            if not live.any():
                break
        n_success += int(success.sum())
        for i, env in enumerate(envs):
            steps_total += len(record[i]["action"])
            if success[i] or failures:
                writer.append(record[i]["state"], record[i]["action"], record[i]["n_contacts"],
                              record[i]["img"] if images else None)
                kept += 1
                lengths.append(len(record[i]["action"]))
            env.close()
    writer.close()
    wall = time.perf_counter() - start
    return _summary(out, attrs, len(seeds), kept, lengths, steps_total, wall, images,
                    planning_s=expert.planning_s, successes=int(n_success))


def export_logpush(dataset, out, images: bool = True, progress: bool = True) -> dict:
    """A LogPush push-T dataset (its folder or ``.zarr``, successful episodes) as
    ``out/pusht.zarr`` in gym-pusht's frame (module docstring)."""
    from logpush_env.gym_pusht import adapter_target, pd_coefficients, pd_substeps
    from logpush_env.params import preset

    from .datasets import read_zarr, replay_path

    start = time.perf_counter()
    data = read_zarr(replay_path(dataset), images=False)
    if data.n_episodes == 0:
        raise ValueError(f"{str(dataset)!r} holds no episodes to export")
    params = preset(data.attrs.get("preset", "pusht_gym"))
    if not params.rotation:
        raise ValueError(f"{str(dataset)!r} holds {params.name!r} demonstrations; the push-T layout needs push-T with rotation")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    attrs = {"source": f"LogPush dataset {stored_path(replay_path(dataset))}", "model": params.name,
             "planner": data.attrs.get("planner"), "teacher": data.attrs.get("teacher")}
    writer = PushTZarrWriter(out / ZARR_NAME, images, attrs)
    from logpush_env.gym_pusht import _make_world

    world = _make_world("state")  # gym-pusht's PD law: its gains and substeps
    kp, kv, dt = world.k_p, world.k_v, world.dt
    substeps = int(round(1 / (dt * world.control_hz)))
    world.close()
    coefficients = pd_coefficients(kp, kv, dt, substeps)
    lengths, ends = [], data.meta["episode_ends"]
    frames = np.zeros((0, 96, 96, 3), np.uint8)
    for i in tqdm(range(data.n_episodes), desc="export", unit="episode", disable=not progress):
        steps = data.episode(i)
        q = steps["state"]
        states_px = np.array([state_to_gym(row) for row in q])
        desired_px = points_to_gym(steps["target"])
        actions, velocity = [], np.zeros(2)
        for t in range(len(q)):
            target = adapter_target(desired_px[t], states_px[t, :2], velocity, coefficients)
            velocity = pd_substeps(states_px[t, :2], velocity, target, kp, kv, dt, substeps)[1]
            actions.append(target)
        states_px[:, 4] %= 2 * np.pi  # gym-pusht's observation wraps the angle
        if images and len(frames) < len(q):  # the frames of the next episodes, a fixed-size batch at a time
            first = int(ends[i - 1]) if i else 0
            frames = np.concatenate([frames, frame_batch(params, data, first)])
        writer.append(states_px, actions, touching(params, q), frames[: len(q)] if images else None)
        frames = frames[len(q):]
        lengths.append(len(q))
    writer.close()
    return _summary(out, attrs, data.n_episodes, data.n_episodes, lengths, int(sum(lengths)),
                    time.perf_counter() - start, images)


def frame_batch(params, data, start: int) -> np.ndarray:
    """gym-pusht-style frames of ``FRAME_BATCH`` steps of ``data`` from step ``start`` on (one
    compiled shape: the batch is padded past the dataset's end and cut back)."""
    from logpush_env.gym_raster import render_gym_frames

    ends = data.meta["episode_ends"]
    stop = min(start + FRAME_BATCH, int(ends[-1]))
    goals = np.repeat(data.meta["goal"], np.diff(np.concatenate([[0], ends])), axis=0)[start:stop]
    qs = data.data["state"][start:stop]
    pad = FRAME_BATCH - len(qs)
    qs, goals = np.concatenate([qs, np.repeat(qs[-1:], pad, 0)]), np.concatenate([goals, np.repeat(goals[-1:], pad, 0)])
    return render_gym_frames(params, qs, goals)[: stop - start]


def touching(params, qs, within: float = 1e-3) -> np.ndarray:
    """1.0 where the pusher (disk) is within ``within`` (m) of the T at configurations (T, 5), else 0."""
    import shapely

    from logpush_env.coverage import outline

    c, s = np.cos(qs[:, 4]), np.sin(qs[:, 4])
    corners = outline(params.boxes)
    polygons = [shapely.Polygon(corners @ np.array([[ci, -si], [si, ci]]).T + q[2:4]) for ci, si, q in zip(c, s, qs)]
    gaps = shapely.distance(shapely.points(qs[:, :2]), polygons) - params.pusher_radius
    return (gaps <= within).astype(np.float64)


def _summary(out: Path, attrs: dict, episodes: int, kept: int, lengths, steps_total: int, wall: float, images: bool,
             **extra) -> dict:
    import zarr

    disk = sum(p.stat().st_size for p in (out / ZARR_NAME).rglob("*") if p.is_file())
    summary = {**attrs, "episodes": int(episodes), "kept": int(kept),
               "success_rate": extra.pop("successes", kept) / max(episodes, 1),
               "steps_kept": int(sum(lengths)), "steps_total": int(steps_total), "images": images,
               "wall_time_s": wall, "episodes_per_s": episodes / wall, "disk_bytes": int(disk),
               "zarr": ZARR_NAME, "zarr_version": zarr.__version__, "scale_px_per_m": SCALE, **extra}
    write_text(out / SUMMARY_NAME, json.dumps(summary, indent=2))
    return summary


def _export(args) -> dict:
    return export_logpush(args.dataset, args.out, images=not args.no_images, progress=not args.no_progress)


def add_subcommands(subparsers) -> None:
    """Add ``export-pusht`` to an argparse subparsers object."""
    cmd = subparsers.add_parser("export-pusht", help="a LogPush push-T dataset in Diffusion Policy's push-T zarr layout "
                                                     "(gym-pusht pixels, absolute targets)")
    cmd.add_argument("dataset", help="a `logpush demos` output directory or its demos.zarr (push-T with rotation)")
    cmd.add_argument("out", help="output directory: pusht.zarr and pusht.json")
    cmd.add_argument("--no-images", action="store_true", help="leave out data/img (the keypoint version)")
    cmd.add_argument("--no-progress", action="store_true")
    cmd.set_defaults(func=_export)
