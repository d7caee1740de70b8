"""The pixel student in gym-pusht, fed gym-pusht's own frames or LogPush's gym-style raster
of the same true state: how much of its shortfall is the frames' difference.

    python benchmarks/frame_gap.py [--model models/student_pusht_gym_shacbest_gym_pixels]
                                   [--episodes 40] [--first-seed 1000] [--out docs/frame_gap]

Both runs play the same gym-pusht episodes through the bridge (``obs_type="gym_pixels"``); in
the second the student sees ``gym_raster.render_gym_frames`` of the mapped true state instead of
the frame gym-pusht drew (equal but for pymunk's collision marks, since the rasterizer follows
pygame's rules; the earlier raster differed by about 0.3 of 255 on average).  The two run side
by side on spawned workers.  Prints a table and writes ``frame_gap.json`` (per episode: success, best coverage, steps) and the per-frame
pixel differences of the first episodes.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

FRAMES = ("gym-pusht", "logpush raster")


def play(model: str, frames: str, episodes: int, first_seed: int) -> list:
    """``episodes`` gym-pusht episodes of the student at ``model`` seeing ``frames``: per episode
    its seed, success (gym-pusht's), best coverage and steps."""
    import logpush_env  # noqa: F401
    from agents.models import load_agent
    from logpush_env.gym_frame import state_to_logpush
    from logpush_env.gym_pusht import GymPushTEnv
    from logpush_env.gym_raster import render_gym_frames

    agent = load_agent(model)
    env = GymPushTEnv(obs_type="gym_pixels", model="pusht_gym")
    rows = []
    for seed in range(first_seed, first_seed + episodes):
        obs, info = env.reset(seed=seed)
        agent.reset()
        best, success = 0.0, False
        for steps in range(1, 301):
            if frames == "logpush raster":
                obs = render_gym_frames(env.params, state_to_logpush(info["gym_state"])[None], env.goal)[0]
            obs, _, _, _, info = env.step(np.asarray(agent.act(obs)).reshape(2))
            best = max(best, float(info["coverage"]))
            if info["is_success"]:
                success = True
                break
        rows.append({"seed": seed, "success": success, "max_coverage": best, "steps": steps})
    env.close()
    return rows


def frame_differences(episodes: int = 3, steps: int = 30, seed: int = 1000) -> dict:
    """gym-pusht's frame against LogPush's raster of the same state, over random pushes: the mean
    absolute difference (of 255), the largest, and the pixels per frame more than 10 apart."""
    from logpush_env.gym_frame import state_to_logpush
    from logpush_env.gym_pusht import GymPushTEnv
    from logpush_env.gym_raster import render_gym_frames

    env, rng, found = GymPushTEnv(obs_type="gym_pixels", model="pusht_gym"), np.random.default_rng(seed), []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        for _ in range(steps):
            raster = render_gym_frames(env.params, state_to_logpush(info["gym_state"])[None], env.goal)[0]
            d = np.abs(obs.astype(int) - raster.astype(int))
            found.append((d.mean(), d.max(), int((d.max(axis=2) > 10).sum())))
            obs, _, _, _, info = env.step(rng.uniform(-0.3, 0.3, 2))
    env.close()
    found = np.array(found, float)
    return {"frames": len(found), "mean_abs": float(found[:, 0].mean()), "max_abs": float(found[:, 1].max()),
            "pixels_over_10_per_frame": float(found[:, 2].mean())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="models/student_pusht_gym_shacbest_gym_pixels")
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--out", default="docs/frame_gap")
    args = parser.parse_args()
    from agents.evaluation.runs import stored_path
    from agents.executor import run_jobs

    tick = time.perf_counter()
    runs = run_jobs(play, [dict(model=args.model, frames=f, episodes=args.episodes, first_seed=args.first_seed)
                           for f in FRAMES], executor="processes", workers=2, desc="frame gap")
    result = {"model": stored_path(args.model), "episodes": args.episodes, "first_seed": args.first_seed,
              "frame_differences": frame_differences(), "wall_s": time.perf_counter() - tick,
              "runs": {f: {"success_rate": float(np.mean([r["success"] for r in rows])),
                           "max_coverage_mean": float(np.mean([r["max_coverage"] for r in rows])), "episodes": rows}
                       for f, rows in zip(FRAMES, runs)}}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "frame_gap.json").write_text(json.dumps(result, indent=2))
    print("| frames the student sees | success | mean best coverage |\n|---|---|---|")
    for f in FRAMES:
        print(f"| {f} | {result['runs'][f]['success_rate']:.3f} | {result['runs'][f]['max_coverage_mean']:.3f} |")
    print(json.dumps(result["frame_differences"]))


if __name__ == "__main__":
    main()
