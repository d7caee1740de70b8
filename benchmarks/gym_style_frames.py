"""LogPush's gym-pusht-style frames (``obs_type="gym_pixels"``) against gym-pusht's own.

    python benchmarks/gym_style_frames.py [--states 100] [--out docs/gym_pusht]

gym-pusht is reset with seeds 0, 1, ...; its own 96 x 96 observation of each reset state is
compared with LogPush's JAX frame of the mapped state (``gym_raster``): the mean absolute
difference per pixel and channel (0-255), and the share of pixels that differ by more than
8.  Prints a table and writes ``frame_style.csv`` and ``frame_style.png`` (the first state:
gym-pusht's frame, LogPush's, their difference) into ``--out``.
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
import gymnasium as gym
import numpy as np

import logpush_env  # noqa: F401
from agents.evaluation.figures import save_figure
from logpush_env import gym_frame as frame
from logpush_env.gym_raster import render_gym_frames
from logpush_env.params import preset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=100)
    parser.add_argument("--out", default="docs/gym_pusht")
    args = parser.parse_args()
    world = gym.make("gym_pusht/PushT-v0", obs_type="pixels", render_mode="rgb_array").unwrapped
    theirs, qs = [], []
    start = time.perf_counter()
    for seed in range(args.states):
        obs, _ = world.reset(seed=seed)
        qs.append(frame.state_to_logpush([*world.agent.position, *world.block.position, world.block.angle]))
        theirs.append(obs)
    gym_s = time.perf_counter() - start
    goal = frame.pose_to_logpush(world.goal_pose)
    render_gym_frames(preset("pusht"), np.array(qs), goal)  # the compile, out of the timing
    start = time.perf_counter()
    ours = render_gym_frames(preset("pusht"), np.array(qs), goal)
    ours_s = time.perf_counter() - start
    difference = np.abs(ours.astype(float) - np.array(theirs, float))
    mean = difference.mean((1, 2, 3))
    off = (difference.max(-1) > 8).mean((1, 2))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "frame_style.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["seed", "mean_abs_difference", "share_of_pixels_off_by_more_than_8"])
        writer.writerows([[s, f"{m:.4f}", f"{o:.5f}"] for s, (m, o) in enumerate(zip(mean, off))])
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(9, 3.2))
    for ax, image, title in zip(axes, (theirs[0], ours[0], difference[0].mean(-1)),
                                ("gym-pusht's frame", "LogPush gym_pixels", f"|difference|, mean {mean[0]:.2f}")):
        ax.imshow(image, cmap="magma" if image.ndim == 2 else None, vmin=0, vmax=255 if image.ndim == 3 else 64)
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    save_figure(fig, out / "frame_style.png")
    print("| states | mean abs difference (0-255) | worst state | pixels off by > 8 | gym-pusht reset + render (s) "
          "| LogPush frames (s) |")
    print("|---|---|---|---|---|---|")
    print(f"| {args.states} | {mean.mean():.3f} | {mean.max():.3f} | {100 * off.mean():.2f}% | {gym_s:.2f} | {ours_s:.3f} |")


if __name__ == "__main__":
    main()
