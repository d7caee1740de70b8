"""The ``logpush`` command line."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from .params import PRESETS


def _positive_float(text):
    value = float(text)
    if not value > 0 or not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _positive_int(text):
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be an integer > 0, got {text!r}")
    return value


def simulate(args) -> dict:
    """Scripted straight push of the block; writes simulate.png and simulate.json."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .params import preset
    from .rendering import draw_trajectory
    from .scripted import straight_push

    params = preset(args.preset, rho=args.rho) if args.rho else preset(args.preset)
    start = time.perf_counter()
    run = straight_push(params, steps=args.steps, angle=args.angle, offset=args.offset)
    wall = time.perf_counter() - start
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5, 5))
    title = f"{args.preset}, rho = {params.rho:g} N m, {args.steps} steps"
    from .functional import default_goal

    draw_trajectory(ax, params, run.states, goal=np.asarray(default_goal(params)), title=title)
    fig.savefig(out / "simulate.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    first, last = run.states[0], run.states[-1]
    summary = {
        "preset": args.preset,
        "rho": float(params.rho),
        "steps": args.steps,
        "block_displacement_m": float(np.linalg.norm(last[2:4] - first[2:4])),
        "block_rotation_rad": float(last[4] - first[4]) if params.rotation else 0.0,
        "pusher_displacement_m": float(np.linalg.norm(last[:2] - first[:2])),
        "min_gap_m": float(run.min_gaps.min()),
        "max_force_N": float(run.forces.max()),
        "solver_iterations_mean": float(run.iterations.mean()),
        "solver_iterations_max": int(run.iterations.max()),
        "converged_fraction": float(run.converged.mean()),
        "wall_time_s": wall,
        "picture": str(out / "simulate.png"),
    }
    (out / "simulate.json").write_text(json.dumps(summary, indent=2))
    return summary


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="logpush", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="scripted push of the block: a picture and a summary")
    sim.add_argument("--preset", choices=PRESETS, default="pusht")
    sim.add_argument("--rho", type=_positive_float, default=None, help="barrier weight, N m (preset default)")
    sim.add_argument("--steps", type=_positive_int, default=40)
    sim.add_argument("--angle", type=float, default=0.0, help="block angle at the start, rad (rotating preset)")
    sim.add_argument("--offset", type=float, default=0.02, help="sideways offset of the push from the centre, m")
    sim.add_argument("--out", default="logpush_out")
    sim.set_defaults(func=simulate)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    result = args.func(args)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
