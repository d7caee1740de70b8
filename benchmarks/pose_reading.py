"""How well the readers of the state read the pose off frames (the colour moments'
``pose_reader`` and the learned ``keypoint_reader``): LogPush's drawings of random scenes, and
gym-pusht's own frames along each stored reader's own episodes in gym-pusht.

    python benchmarks/pose_reading.py [--models models/reader_pusht_gym_shacselected_gym_pixels
        models/keypoints_pusht_gym_shacselected_gym_pixels] [--episodes 20] [--scenes 2048] [--out docs/gym_pusht]

The episodes are gym-pusht's seeds 0, 1, ... (no reported row uses seeds below 1000); the
reader and its state policy act on gym-pusht's frame alone, and each step's reading is set
against gym-pusht's own state.  Prints a table (mean, 95th percentile, worst: block position
and pusher position in gym-pusht's screen px, block angle in degrees) and writes it to
``pose_reading.csv`` in ``--out``.
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from agents.evaluation.runs import saved_algo
from agents.models import load_agent
from agents.perception.pose_reader import PRESET, draw_scenes, reading_errors, sample_scenes
from logpush_env.gym_pusht import GymPushTEnv
from logpush_env.params import preset

READERS = ("models/reader_pusht_gym_shacselected_gym_pixels", "models/keypoints_pusht_gym_shacselected_gym_pixels")
COLUMNS = ("reader", "frames", "n", "block_px_mean", "block_px_p95", "block_px_max", "angle_deg_mean", "angle_deg_p95",
           "angle_deg_max", "pusher_px_mean", "pusher_px_p95", "pusher_px_max", "success")


def gym_pusht_readings(agent, episodes: int):
    """(states read, mapped states, successes) along the agent's own gym-pusht episodes."""
    env = GymPushTEnv(obs_type="gym_pixels", model=PRESET, rho=agent.rho)
    read, true, success = [], [], []
    for seed in range(episodes):
        frame, info = env.reset(seed=seed)
        agent.reset()
        for _ in range(300):
            state = agent.read(frame[None])
            read.append(state[0])
            true.append(env.q.copy())
            frame, _, terminated, truncated, info = env.step(agent.policy.act(state)[0])
            if terminated or truncated:
                break
        success.append(info["is_success"])
    env.close()
    return np.array(read), np.array(true), float(np.mean(success))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=list(READERS))
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--scenes", type=int, default=2048)
    parser.add_argument("--out", default="docs/gym_pusht")
    args = parser.parse_args()
    params = preset(PRESET)
    start = time.perf_counter()
    q = sample_scenes(params, args.scenes, np.random.default_rng(12345))  # a seed no training uses
    frames = draw_scenes(params, q)
    rows = []
    for model in args.models:
        agent, reader = load_agent(model), saved_algo(model)
        rows.append({"reader": reader, "frames": "LogPush's drawings of random scenes",
                     **reading_errors(agent.read(frames), q), "success": ""})
        read, true, success = gym_pusht_readings(agent, args.episodes)
        rows.append({"reader": reader, "frames": f"gym-pusht's own, its seeds 0-{args.episodes - 1}",
                     **reading_errors(read, true), "success": f"{success:.2f}"})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "pose_reading.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows({k: (f"{v:.3f}" if isinstance(v, float) else v) for k, v in r.items()} for r in rows)
    print(f"{'reader':16s} {'frames':44s} {'n':>6s} {'block px mean/p95/max':>24s} {'angle deg mean/p95/max':>24s} "
          f"{'pusher px mean/p95':>20s} success")
    for r in rows:
        print(f"{r['reader']:16s} {r['frames']:44s} {r['n']:6d} {r['block_px_mean']:8.2f}{r['block_px_p95']:8.2f}{r['block_px_max']:8.2f} "
              f"{r['angle_deg_mean']:8.2f}{r['angle_deg_p95']:8.2f}{r['angle_deg_max']:8.2f} "
              f"{r['pusher_px_mean']:10.2f}{r['pusher_px_p95']:10.2f} {r['success']}")
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
