"""Episodes of one controller in one single env (LogPush's, or gym-pusht through the bridge),
and the evaluation of a stored model in a chosen world.

A world is an env id: ``logpush`` (the model's own env) or ``gym-pusht`` (gym-pusht,
pymunk, stepped by ``logpush_env.gym_pusht``).  In gym-pusht an episode is gym-pusht's own
seeded start, and its metrics are LeRobot's: ``pc_success`` (the percentage of episodes
with coverage > 0.95 at some step; the episode ends there) and ``avg_max_reward``, the
average over episodes of the maximum reward clip(coverage / 0.95, 0, 1).  A learned
policy there reads only gym-pusht's own observation (``logpush_env.gym_pusht``).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from logpush_env.registration import GYM_PUSHT_ID

from .evaluate import write_csv
from .runs import seed_dirs

WORLDS = {"gym-pusht": GYM_PUSHT_ID}  # the independent worlds, by name
SUCCESS_THRESHOLD = 0.95  # gym-pusht's coverage line (its reward is clip(coverage / 0.95, 0, 1))
EPISODE_KEYS = ("seed", "success", "steps_to_success", "steps", "final_coverage", "final_pos_error_m",
                "final_angle_error_rad", "max_coverage", "compute_s")


def world_id(world: str) -> str:
    """The env id of ``world`` (a ValueError names an unknown one)."""
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; choose one of {sorted(WORLDS)}")
    return WORLDS[world]


def max_reward(max_coverage: float) -> float:
    """gym-pusht's reward at the episode's best coverage: clip(coverage / 0.95, 0, 1)."""
    return float(np.clip(max_coverage / SUCCESS_THRESHOLD, 0.0, 1.0))


def run_episode(env, controller, seed: int, max_steps: int):
    """One task: reset with ``seed``, act until success or the time limit.
    Returns the row (EPISODE_KEYS; errors in m and rad; compute_s: the controller's time)
    and the states visited (T+1, nq)."""
    obs, info = env.reset(seed=seed)
    controller.reset()
    states, compute, steps, success_at = [env.unwrapped.q], 0.0, 0, None
    best = info["coverage"]
    for steps in range(1, max_steps + 1):
        start = time.perf_counter()
        action = controller.act(obs)
        compute += time.perf_counter() - start
        obs, _, terminated, truncated, info = env.step(np.asarray(action).reshape(2))
        states.append(env.unwrapped.q)
        best = max(best, info["coverage"])
        if info["is_success"] and success_at is None:
            success_at = steps
        if terminated or truncated:
            break
    row = {
        "seed": seed,
        "success": bool(info["is_success"]),
        "steps_to_success": success_at,
        "steps": steps,
        "final_coverage": info["coverage"],
        "final_pos_error_m": info["pos_error"],
        "final_angle_error_rad": info["angle_error"],
        "max_coverage": float(best),
        "compute_s": compute,
    }
    return row, np.array(states)


def check_counts(episodes, batch, first_seed) -> None:
    """A ValueError naming a bad episode count, batch (>= 1) or first gym-pusht seed (>= 0)."""
    for name, value, least in (("episodes", episodes, 1), ("batch", batch, 1), ("first_seed", first_seed, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
            raise ValueError(f"{name} must be an integer >= {least}, got {value!r}")


def world_summary(rows) -> dict:
    """Success rate and mean max reward over episodes, each with a 95% bootstrap interval over episodes."""
    from .statistics import interval_estimates

    success = [[float(r["success"])] for r in rows]
    reward = [[max_reward(r["max_coverage"])] for r in rows]
    est = interval_estimates({"success": success, "reward": reward})
    return {"episodes": len(rows), "pc_success": 100.0 * est["success"]["mean"],
            "avg_max_reward": est["reward"]["mean"], "success_rate": est["success"]["mean"],
            "success_ci": est["success"]["mean_ci"], "max_reward_mean": est["reward"]["mean"],
            "max_reward_ci": est["reward"]["mean_ci"]}


def check_acts_in_push_t(model_dir, world: str) -> None:
    """A ValueError where the model in ``model_dir`` (or a sweep's first seed) was trained on
    a preset that is not push-T with rotation, which is what ``world`` is."""
    from logpush_env.params import preset

    from .runs import RUN_FILE
    from .suites import preset_of

    run_path = (seed_dirs(model_dir) or [Path(model_dir)])[0] / RUN_FILE
    if not run_path.is_file():
        raise ValueError(f"no {RUN_FILE} in model directory {str(model_dir)!r}: not a `logpush train` output")
    name = preset_of(json.loads(run_path.read_text())["env_id"])
    if not preset(name).rotation:
        raise ValueError(f"the model in {str(model_dir)!r} was trained on the {name!r} preset, which cannot act in "
                         f"{world} (push-T with rotation): use a pusht or pusht_gym model")


def evaluate_in_world(model_dir, load, world: str = "gym-pusht", episodes: int = 100, first_seed: int = 0,
                      max_steps: int = 300, out=None, progress: bool = True, executor: str = "local",
                      workers: int | None = None, address: str | None = None) -> dict:
    """The model in ``model_dir`` (``load(model_dir)``: its agent, a module-level function)
    on ``episodes`` episodes of ``world``, seeds ``first_seed, first_seed + 1, ...``.
    Writes ``episodes.csv`` (EPISODE_KEYS) into ``out`` (default
    ``logpush_out/eval/<model dir name>/<world>``) and returns the summary (``world_summary``).
    A sweep folder (``seed_<k>/``): every seed as a job of ``executor``, and the IQM over
    seeds of success and max reward with 95% stratified bootstrap intervals."""
    if int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")
    if int(first_seed) < 0:
        raise ValueError(f"first_seed must be >= 0 (gym-pusht's seeds), got {first_seed!r}")
    env_id = world_id(world)
    check_acts_in_push_t(model_dir, world)
    out = Path(out) if out is not None else Path("logpush_out/eval") / Path(model_dir).resolve().name / world
    runs = seed_dirs(model_dir)
    if runs:
        from ..executor import run_jobs
        from .statistics import interval_estimates

        jobs = [dict(model_dir=str(run), load=load, world=world, episodes=episodes, first_seed=first_seed,
                     max_steps=max_steps, out=str(out / run.name), progress=False) for run in runs]
        per_seed = run_jobs(evaluate_in_world, jobs, executor=executor, workers=workers, address=address,
                            progress=progress, desc=f"{world} {Path(model_dir).name}")
        est = interval_estimates({"success": [[r["success_rate"]] for r in per_seed],
                                  "reward": [[r["max_reward_mean"]] for r in per_seed]})
        summary = {"model": str(model_dir), "world": world, "episodes": int(episodes), "first_seed": int(first_seed),
                   "seeds": [int(run.name.split("_")[-1]) for run in runs],
                   "success_iqm": est["success"]["iqm"], "success_iqm_ci": est["success"]["iqm_ci"],
                   "max_reward_iqm": est["reward"]["iqm"], "max_reward_iqm_ci": est["reward"]["iqm_ci"],
                   "per_seed": per_seed}
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary
    import gymnasium as gym

    agent = load(model_dir)
    env = gym.make(env_id, obs_type=getattr(agent, "obs_type", "state"), max_episode_steps=max_steps)
    start = time.perf_counter()
    try:
        rows = [run_episode(env, agent, seed, max_steps)[0]
                for seed in tqdm(range(int(first_seed), int(first_seed) + int(episodes)), desc=world, unit="episode",
                                 disable=not progress)]
    finally:
        env.close()
    path = write_csv(rows, out / "episodes.csv", EPISODE_KEYS)
    return {"model": str(model_dir), "iterate": getattr(agent, "iterate", "last"), "world": world,
            "first_seed": int(first_seed), **world_summary(rows),
            "wall_time_s": time.perf_counter() - start, "csv": str(path)}

