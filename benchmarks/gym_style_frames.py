"""LogPush's gym-pusht-style frames (``obs_type="gym_pixels"``) against gym-pusht's own.

    python benchmarks/gym_style_frames.py [--episodes 20] [--steps 30] [--out docs/gym_pusht]

gym-pusht is reset with seeds 0, 1, ... and its agent is sent ``--steps`` times at the T's
origin (plus 10 px of noise), so that most frames have contact.  Its own 96 x 96 observation
of each state is compared with LogPush's JAX frame of the mapped state (``gym_raster``): the
share of frames equal pixel for pixel, the pixels per frame that differ, and of those the
ones nearer pymunk's red collision marks in gym-pusht's frame (which LogPush does not draw).
Prints a table and writes ``frame_style.csv`` (per frame) and ``frame_style.png`` (the frame
with the most differing pixels: gym-pusht's, LogPush's, their difference) into ``--out``.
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

COLLISION_COLOR = (231, 76, 60)  # pymunk's debug-draw colour of collision points
from logpush_env.params import preset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--out", default="docs/gym_pusht")
    args = parser.parse_args()
    world = gym.make("gym_pusht/PushT-v0", obs_type="pixels", render_mode="rgb_array").unwrapped
    rng, theirs, qs, goals, contact = np.random.default_rng(0), [], [], [], []
    start = time.perf_counter()
    for seed in range(args.episodes):
        obs, _ = world.reset(seed=seed)
        info = {"n_contacts": 0}  # no contact before the first push
        for _ in range(args.steps):
            qs.append(frame.state_to_logpush([*world.agent.position, *world.block.position, world.block.angle]))
            goals.append(frame.pose_to_logpush(world.goal_pose))
            theirs.append(obs)
            contact.append(info["n_contacts"] > 0)
            obs, _, _, _, info = world.step(np.array(world.block.position) + rng.normal(0.0, 10.0, 2))
    gym_s = time.perf_counter() - start
    theirs, qs, goals = np.array(theirs), np.array(qs), np.array(goals)
    render_gym_frames(preset("pusht"), qs, goals)  # the compile, out of the timing
    start = time.perf_counter()
    ours = render_gym_frames(preset("pusht"), qs, goals)
    ours_s = time.perf_counter() - start
    differ = (ours != theirs).any(-1)  # (frames, 96, 96)
    red = np.array(COLLISION_COLOR)
    towards_red = differ & (np.abs(theirs.astype(int) - red).sum(-1) < np.abs(ours.astype(int) - red).sum(-1))
    per_frame, red_per_frame = differ.sum((1, 2)), towards_red.sum((1, 2))
    largest = np.abs(ours.astype(int) - theirs.astype(int)).max((1, 2, 3))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "frame_style.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["frame", "contact", "pixels_differing", "pixels_towards_collision_marks", "largest_difference"])
        writer.writerows(zip(range(len(qs)), np.array(contact, int), per_frame, red_per_frame, largest))
    import matplotlib.pyplot as plt

    k = int(np.argmax(per_frame))
    fig, axes = plt.subplots(1, 3, figsize=(9, 3.2))
    difference = np.abs(ours[k].astype(float) - theirs[k]).mean(-1)
    for ax, image, title in zip(axes, (theirs[k], ours[k], difference),
                                ("gym-pusht's frame", "LogPush gym_pixels", f"|difference|: {per_frame[k]} pixels")):
        ax.imshow(image, cmap="magma" if image.ndim == 2 else None, vmin=0, vmax=255 if image.ndim == 3 else 64)
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    save_figure(fig, out / "frame_style.png")
    print("| frames (with contact) | equal pixel for pixel | differing pixels per frame, mean (max) | of them towards "
          "the collision marks | other differing pixels | gym-pusht steps + frames (s) | LogPush frames (s) |")
    print("|---|---|---|---|---|---|---|")
    print(f"| {len(qs)} ({int(np.sum(contact))}) | {(per_frame == 0).mean():.1%} | {per_frame.mean():.2f} "
          f"({per_frame.max()}) | {red_per_frame.sum()} | {per_frame.sum() - red_per_frame.sum()} | {gym_s:.2f} "
          f"| {ours_s:.3f} |")


if __name__ == "__main__":
    main()
