"""Episodes of one controller in one single env (LogPush's, or gym-pusht through the bridge),
and the evaluation of a stored model in a chosen world.

A world is an env id: ``logpush`` (the model's own env) or ``gym-pusht`` (gym-pusht,
pymunk, stepped by ``logpush_env.gym_pusht``).  In gym-pusht an episode is gym-pusht's own
seeded start, and its metrics are LeRobot's: ``pc_success`` (the percentage of episodes
with coverage > 0.95 at some step; the episode ends there) and ``avg_max_reward``, the
average over episodes of the maximum reward clip(coverage / 0.95, 0, 1).  A learned
policy there reads only gym-pusht's own observation (``logpush_env.gym_pusht``); one made
on gym-pusht's own units (an agent with a ``gym_policy``) acts in plain gym-pusht.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from logpush_env.registration import GYM_PUSHT_ID

from .evaluate import max_reward, write_csv
from .runs import seed_dirs

WORLDS = {"gym-pusht": GYM_PUSHT_ID}  # the independent worlds, by name
PLAIN_ID = "gym_pusht/PushT-v0"  # gym-pusht itself, for policies on its own observation and targets
PLAIN_BATCH = 50  # their episodes in lockstep
EPISODE_KEYS = ("seed", "success", "steps_to_success", "steps", "final_coverage", "final_pos_error_m",
                "final_angle_error_rad", "max_coverage", "compute_s")


def world_id(world: str) -> str:
    """The env id of ``world`` (a ValueError names an unknown one)."""
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; choose one of {sorted(WORLDS)}")
    return WORLDS[world]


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


def check_acts_in_push_t(model_dir, env_id: str, world: str) -> None:
    """A ValueError where the model in ``model_dir``, of env ``env_id``, was trained on a
    preset that is not push-T with rotation, which is what ``world`` is."""
    from logpush_env.params import preset

    from .suites import preset_of

    name = preset_of(env_id)
    if not preset(name).rotation:
        raise ValueError(f"the model in {str(model_dir)!r} was trained on the {name!r} preset, which cannot act in "
                         f"{world} (push-T with rotation): use a pusht or pusht_gym model")


def evaluate_in_world(model_dir, load, world: str = "gym-pusht", episodes: int = 100, first_seed: int = 0,
                      max_steps: int = 300, out=None, progress: bool = True, executor: str = "local",
                      workers: int | None = None, address: str | None = None, batch: int = PLAIN_BATCH) -> dict:
    """The model in ``model_dir`` (``load(model_dir)``: its agent, a module-level function)
    on ``episodes`` episodes of ``world``, seeds ``first_seed, first_seed + 1, ...``: through
    the bridge, or, for an agent with a ``gym_policy`` (one on gym-pusht's own observation and
    targets), in plain gym-pusht, ``batch`` episodes in lockstep (``run_plain``).
    Writes ``episodes.csv`` (EPISODE_KEYS) and ``summary.json`` into ``out`` (default
    ``logpush_out/eval/<model dir name>/<world>``) and returns the summary (``world_summary``).
    A sweep folder (``seed_<k>/``): every seed as a job of ``executor``, and the IQM over
    seeds of success and max reward with 95% stratified bootstrap intervals."""
    if int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")
    if int(first_seed) < 0:
        raise ValueError(f"first_seed must be >= 0 (gym-pusht's seeds), got {first_seed!r}")
    check_counts(episodes, batch, first_seed)
    env_id = world_id(world)
    out = Path(out) if out is not None else Path("logpush_out/eval") / Path(model_dir).resolve().name / world
    runs = seed_dirs(model_dir)
    if runs:
        from ..executor import run_jobs
        from .statistics import interval_estimates

        jobs = [dict(model_dir=str(run), load=load, world=world, episodes=episodes, first_seed=first_seed,
                     max_steps=max_steps, out=str(out / run.name), progress=False, batch=batch) for run in runs]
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
    agent = load(model_dir)
    check_acts_in_push_t(model_dir, agent.env_id, world)
    seeds = range(int(first_seed), int(first_seed) + int(episodes))
    start = time.perf_counter()
    plain = getattr(agent, "gym_policy", None)
    if plain is not None:
        rows, where = run_plain(plain, seeds, max_steps, batch, progress), {"world": f"{world} (plain)", "batch": batch}
    else:
        import gymnasium as gym

        env = gym.make(env_id, obs_type=getattr(agent, "obs_type", "state"), max_episode_steps=max_steps)
        try:
            rows = [run_episode(env, agent, seed, max_steps)[0]
                    for seed in tqdm(seeds, desc=world, unit="episode", disable=not progress)]
        finally:
            env.close()
        where = {"world": world}
    path = write_csv(rows, out / "episodes.csv", EPISODE_KEYS)
    summary = {"model": str(model_dir), "iterate": getattr(agent, "iterate", "last"),
               **({"acting": agent.acting} if getattr(agent, "acting", None) else {}), **where,
               "first_seed": int(first_seed), **world_summary(rows), "wall_time_s": time.perf_counter() - start,
               "csv": str(path)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def run_plain(policy, seeds, max_steps: int = 300, batch: int = PLAIN_BATCH, progress: bool = False) -> list[dict]:
    """Episodes of ``policy`` (``reset()``, ``act(states)``: gym-pusht's ``state`` observations
    (B, 5), px and rad, to its absolute targets (B, 2), px) in plain
    ``gym.make("gym_pusht/PushT-v0", obs_type="state")`` on ``seeds``, ``batch`` episodes in
    lockstep (one call for all): rows of EPISODE_KEYS (errors of the mapped pose; no compute time)."""
    import gymnasium as gym
    import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)

    seeds = list(seeds)
    envs = [gym.make(PLAIN_ID, obs_type="state", max_episode_steps=max_steps) for _ in range(min(batch, len(seeds)))]
    rows = []
    bar = tqdm(total=len(seeds), desc="gym-pusht", unit="episode", disable=not progress)
    try:
        for k in range(0, len(seeds), len(envs)):
            chunk = seeds[k : k + len(envs)]
            obs = np.array([env.reset(seed=seed)[0] for env, seed in zip(envs, chunk)])
            policy.reset()
            live = np.ones(len(chunk), bool)
            best, success_at, steps, info = np.zeros(len(chunk)), [None] * len(chunk), np.zeros(len(chunk), int), \
                [None] * len(chunk)
            for t in range(1, max_steps + 1):
                actions = policy.act(obs)
                for i in np.flatnonzero(live):
                    obs[i], _, terminated, truncated, info[i] = envs[i].step(actions[i])
                    best[i], steps[i] = max(best[i], float(info[i]["coverage"])), t
                    if info[i]["is_success"] and success_at[i] is None:
                        success_at[i] = t
                    live[i] = not (terminated or truncated)
                if not live.any():
                    break
            rows += [{"seed": seed, "success": bool(info[i]["is_success"]), "steps_to_success": success_at[i],
                      "steps": int(steps[i]), "final_coverage": float(info[i]["coverage"]),
                      **pose_errors(info[i]["block_pose"]), "max_coverage": float(best[i]), "compute_s": None}
                     for i, seed in enumerate(chunk)]
            bar.update(len(chunk))
    finally:
        bar.close()
        for env in envs:
            env.close()
    return rows


def pose_errors(block_pose_px) -> dict:
    """LogPush's final position (m) and angle (rad) errors of gym-pusht's block pose (px, rad)."""
    from logpush_env.gym_frame import pose_to_logpush
    from logpush_env.params import GOAL_ANGLE

    x, y, theta = pose_to_logpush(block_pose_px)
    diff = theta - GOAL_ANGLE
    return {"final_pos_error_m": float(np.hypot(x, y)),
            "final_angle_error_rad": float(abs(np.arctan2(np.sin(diff), np.cos(diff))))}
