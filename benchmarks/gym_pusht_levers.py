"""Which difference between LogPush's push-T and gym-pusht costs what: iLQR MPC executed in
gym-pusht (through the bridge), planning on models that differ from the ``pusht`` preset in
one calibrated parameter at a time, with the default cost and with the precision weights
(w_position = w_angle = 30), and with the plain PD target instead of the landing adapter.

    python benchmarks/gym_pusht_levers.py [--episodes 20] [--first-seed 100] [--out docs/gym_pusht/levers.csv]

Prints a table (success, mean max reward, final coverage, planning s per episode) and writes
it as CSV.  Episodes are gym-pusht's seeds ``first_seed ...``: by default 100-119, disjoint
from the comparison's 0-99 and from the episodes 0-9 on which the precision weights were chosen.
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import logpush_env  # noqa: F401
from agents.evaluation.episodes import max_reward, run_episode
from logpush_env.gym_pusht import GymPushTEnv
from logpush_env.params import preset
from planners.factory import make_controller

PRECISION = {"w_position": 30.0, "w_angle": 30.0}
CALIBRATED = preset("pusht_gym")
BASE = preset("pusht")
ONE_AT_A_TIME = {
    "frictionless": dict(friction=False, mu=0.0),
    "stiff pusher (k_a)": dict(k_a=CALIBRATED.k_a),
    "inertia": dict(inertia=CALIBRATED.inertia),
    "centre of mass": dict(com_y=CALIBRATED.com_y),
    "rho": dict(rho=CALIBRATED.rho),
}


def configurations():
    """(name, model, cost weights, adapter) of each row."""
    yield "pusht preset, default cost", BASE, {}, "land"
    yield "pusht_gym (calibrated), default cost", CALIBRATED, {}, "land"
    yield "pusht preset, precision cost", BASE, PRECISION, "land"
    for name, change in ONE_AT_A_TIME.items():
        yield f"pusht + {name} only, precision cost", BASE.replace(**change), PRECISION, "land"
    yield "pusht_gym (calibrated), precision cost", CALIBRATED, PRECISION, "land"
    yield "pusht_gym, precision cost, plain PD target", CALIBRATED, PRECISION, "target"


def run(model, weights, adapter, seeds, max_steps=300) -> dict:
    env = gym.wrappers.TimeLimit(GymPushTEnv(model=model, adapter=adapter), max_steps)
    controller = make_controller("ilqr", env, **weights)
    rows = [run_episode(env, controller, int(seed), max_steps)[0] for seed in seeds]
    env.close()
    return {"success": float(np.mean([r["success"] for r in rows])),
            "max_reward": float(np.mean([max_reward(r["max_coverage"]) for r in rows])),
            "final_coverage": float(np.mean([r["final_coverage"] for r in rows])),
            "planning_s_per_episode": float(np.mean([r["compute_s"] for r in rows]))}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=100)
    parser.add_argument("--out", default="docs/gym_pusht/levers.csv")
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    rows = []
    for name, model, weights, adapter in tqdm(list(configurations()), desc="levers", unit="model"):
        rows.append({"model": name, "episodes": args.episodes, **run(model, weights, adapter, seeds)})
    keys = list(rows[0])
    print("| " + " | ".join(keys) + " |\n|" + "---|" * len(keys))
    for row in rows:
        print("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in row.values()) + " |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    main()
