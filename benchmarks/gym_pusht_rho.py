"""The smoothing question asked in the independent world: success in gym-pusht against the rho
the planners planned at (and SHAC was trained at), next to the same methods executed in LogPush
at near-hard contact (rho 1e-6).

    python benchmarks/gym_pusht_rho.py [--tasks 20] [--out docs/gym_pusht]

Planners: iLQR MPC and MPPI on the calibrated model (``pusht_gym``) with the precision weights,
planning at each rho of ``--rhos``.  SHAC: the stored sweeps named by ``--shac`` (trained on the
calibrated env), each at the rho it was trained down to.  gym-pusht episodes are
its seeds 0 ... tasks-1; LogPush tasks are the first ``--tasks`` of the ``pusht_gym`` test suite,
executed at rho 1e-6.  Writes ``rho.csv`` and ``rho.png`` into ``--out``.
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import logpush_env  # noqa: F401
from agents.evaluation.episodes import run_episode
from agents.evaluation.runs import seed_dirs
from agents.evaluation.suites import standard_suite
from agents.models import load_agent
from logpush_env.registration import GYM_PUSHT_ID
from planners.factory import make_controller

CALIBRATED_ID = "logpush_env/PushTGym-v0"
EXEC_RHO = 1e-6  # N m: LogPush executed at near-hard contact
PRECISION = {"w_position": 30.0, "w_angle": 30.0}
PLANNER_RHO = {"ilqr": "final_rho", "mppi": "model_rho"}  # the option that sets the planning rho


def world_env(world: str):
    if world == "gym-pusht":
        return gym.make(GYM_PUSHT_ID, model="pusht_gym")
    return gym.make(CALIBRATED_ID, rho=EXEC_RHO)


def seeds_of(world: str, tasks: int):
    return list(range(tasks)) if world == "gym-pusht" else list(standard_suite(CALIBRATED_ID, "test", tasks).seeds)


def success(env, controller, seeds) -> float:
    return float(np.mean([run_episode(env, controller, seed, 300)[0]["success"] for seed in seeds]))


def shac_runs(folders):
    """(trained rho, run dirs) of each stored SHAC sweep (or run) in ``folders``, trained on the calibrated env."""
    found = []
    for folder in map(Path, folders):
        runs = seed_dirs(folder) or [folder]
        record = json.loads((runs[0] / "run.json").read_text())
        if record["env_id"] != CALIBRATED_ID:
            raise ValueError(f"{str(folder)!r} was trained on {record['env_id']!r}, not {CALIBRATED_ID!r}")
        found.append((float(record["rho"]), runs))
    return sorted(found, key=lambda item: item[0])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--rhos", type=float, nargs="+", default=[1e-2, 1e-3, 1e-4, 1e-5, 1e-6])
    parser.add_argument("--shac", nargs="*", default=[], help="SHAC sweeps trained on the calibrated env")
    parser.add_argument("--planners", nargs="*", default=list(PLANNER_RHO), choices=list(PLANNER_RHO))
    parser.add_argument("--out", default="docs/gym_pusht")
    args = parser.parse_args()
    jobs = [("iLQR MPC" if p == "ilqr" else "MPPI", p, rho) for p in args.planners for rho in args.rhos]
    rows = []
    for world in ("gym-pusht", "logpush"):
        env, seeds = world_env(world), seeds_of(world, args.tasks)
        for method, planner, rho in tqdm(jobs, desc=f"planners in {world}", unit="rho"):
            controller = make_controller(planner, env, **{PLANNER_RHO[planner]: rho}, **PRECISION)
            rows.append({"method": method, "rho": rho, "world": world, "runs": 1,
                         "success_rate": success(env, controller, seeds)})
        for rho, runs in tqdm(shac_runs(args.shac), desc=f"SHAC in {world}", unit="rho"):
            rates = [success(env, load_agent(run), seeds) for run in runs]
            rows.append({"method": "SHAC", "rho": rho, "world": world, "runs": len(runs),
                         "success_rate": float(np.mean(rates))})
        env.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "rho.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    plot(rows, out / "rho.png", args.tasks)
    for row in rows:
        print(row)


def plot(rows, path, tasks: int):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agents.evaluation.figures import save_figure

    from agents.compare.style import style

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for method in dict.fromkeys(r["method"] for r in rows):
        for world, line in (("gym-pusht", "-"), ("logpush", ":")):
            mine = sorted((r["rho"], r["success_rate"]) for r in rows if r["method"] == method and r["world"] == world)
            if mine:
                label = f"{method}, in {'gym-pusht' if world == 'gym-pusht' else 'LogPush at rho 1e-6'}"
                ax.plot(*zip(*mine), line, label=label, **style(method))
    ax.set(xscale="log", xlabel="rho planned at (planners) or trained down to (SHAC), N m",
           ylabel=f"success ({tasks} episodes)", ylim=(-0.03, 1.03),
           title="push-T on the calibrated model, executed in gym-pusht")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path, dpi=120)


if __name__ == "__main__":
    main()
