"""The ``plan`` and ``smoothing`` subcommands of the ``logpush`` command line (``add_subcommands``)."""
from __future__ import annotations

import json
from pathlib import Path


def run_plan(args) -> dict:
    """Run the paper's experiments; writes PNGs, GIFs and plan.json into ``args.out``."""
    import matplotlib

    matplotlib.use("Agg")
    from .experiments import run_all

    summary = run_all(args.out, horizon=args.horizon, rotation_horizon=args.rotation_horizon)
    (Path(args.out) / "plan.json").write_text(json.dumps(summary, indent=2))
    return summary


def run_smoothing(args) -> dict:
    """Run the smoothing study; writes CSVs, PNGs and smoothing.json into ``args.out``."""
    import matplotlib

    matplotlib.use("Agg")
    from .smoothing import run_study

    summary = run_study(args.out, quick=args.quick, seed=args.seed)
    (Path(args.out) / "smoothing.json").write_text(json.dumps(summary, indent=2))
    return summary


def add_plan(subparsers) -> None:
    """Add ``plan`` (the paper's experiments: Figs. 4-7) to an argparse subparsers object."""
    from logpush_env.cli import _positive_int  # imported here: logpush_env.cli imports this module

    cmd = subparsers.add_parser("plan", help="contact-implicit trajectory optimization: the paper's experiments")
    cmd.add_argument("--horizon", type=_positive_int, default=60, help="steps, rotation-free push-T")
    cmd.add_argument("--rotation-horizon", type=_positive_int, default=80, help="steps, push-T with rotation")
    cmd.add_argument("--out", default="logpush_out/plan")
    cmd.set_defaults(func=run_plan)


def add_smoothing(subparsers) -> None:
    """Add ``smoothing`` (analytic vs randomized smoothing: gradients and planning) to an
    argparse subparsers object."""
    cmd = subparsers.add_parser("smoothing", help="analytic (rho) vs randomized (noise) smoothing: gradients and planners")
    cmd.add_argument("--quick", action="store_true", help="small sweeps and one task (about a minute)")
    cmd.add_argument("--seed", type=int, default=0, help="seed of the sampled noise")
    cmd.add_argument("--out", default="logpush_out/smoothing")
    cmd.set_defaults(func=run_smoothing)
