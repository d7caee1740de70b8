"""The ``logpush`` command line."""
from __future__ import annotations

import argparse
import json
import sys
import time
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from .params import PRESETS

PLUGIN_GROUP = "logpush.commands"  # entry points, each named as the subcommand its function adds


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


def forcefield(args) -> dict:
    """Force felt by the pusher around the block for several rho; writes forcefield.png."""
    from .forcefield import plot_force_fields
    from .params import preset

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"forcefield_{args.preset}.png"
    profile = plot_force_fields(preset(args.preset), args.rho, path, n=args.grid, extent=args.extent)
    return {"picture": str(path), "force_along_x_axis_N": profile}


def animate(args) -> dict:
    """A GIF of one episode driven by a scripted straight push or by random actions."""
    import gymnasium as gym

    from .animation import record_episode
    from .registration import ENV_IDS

    env_id = {v: k for k, v in ENV_IDS.items()}[args.preset]
    env = gym.make(env_id, render_mode="rgb_array", draw_forces=True, **({"rho": args.rho} if args.rho else {}))
    rng = np.random.default_rng(args.seed)
    if args.policy == "random":
        actions = rng.uniform(-1, 1, (args.steps, 2))
        options = None
    else:
        from .scripted import push_actions, push_start

        params = env.unwrapped.params
        angle = 0.0 if params.rotation else params.fixed_angle
        options = {"reset_to_state": push_start(params, angle, offset=args.offset)}
        actions = push_actions(angle, args.steps)
    out = Path(args.out)
    path, info = record_episode(env, out / f"episode_{args.preset}.gif", actions=actions, seed=args.seed, options=options)
    return {"gif": str(path), "final_coverage": info["coverage"], "steps": len(actions)}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or, when ``command`` names one from another package
    (an entry point of ``PLUGIN_GROUP``), of the built-in ones and that one only: a command
    imports no other command's modules."""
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

    field = sub.add_parser("forcefield", help="force felt by the pusher around the block, several rho (PNG)")
    field.add_argument("--preset", choices=PRESETS, default="box")
    field.add_argument("--rho", type=_positive_float, nargs="+", default=[1e-2, 1e-3, 1e-4])
    field.add_argument("--grid", type=_positive_int, default=81, help="grid points per side")
    field.add_argument("--extent", type=_positive_float, default=0.2, help="grid half width, m")
    field.add_argument("--out", default="logpush_out")
    field.set_defaults(func=forcefield)

    anim = sub.add_parser("animate", help="GIF of an episode (scripted push or random actions)")
    anim.add_argument("--preset", choices=PRESETS, default="pusht")
    anim.add_argument("--policy", choices=("push", "random"), default="push")
    anim.add_argument("--rho", type=_positive_float, default=None)
    anim.add_argument("--steps", type=_positive_int, default=40)
    anim.add_argument("--offset", type=float, default=0.02, help="sideways offset of the scripted push, m")
    anim.add_argument("--seed", type=int, default=0)
    anim.add_argument("--out", default="logpush_out")
    anim.set_defaults(func=animate)

    plugins = entry_points(group=PLUGIN_GROUP)  # plan, train, evaluate, ... from the other packages
    named = [plugin for plugin in plugins if plugin.name == command]
    for plugin in named or plugins:
        plugin.load()(sub)
    return parser


def main(argv=None) -> int:
    """Run a subcommand and print its JSON summary; bad input (a ValueError, or a path the
    system refuses: an OSError) ends it with one line, ``logpush <command>: error: ...``,
    and exit status 2, as argparse does for its own."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except ValueError as error:
        parser.exit(2, f"{parser.prog} {args.command}: error: {error}\n")
    except OSError as error:  # a path that cannot be made, read or written
        where = f" {error.filename!r}" if error.filename else ""
        parser.exit(2, f"{parser.prog} {args.command}: error: cannot use{where}: {error.strerror or error}\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
