"""The ``plan`` subcommand of the ``logpush`` command line (``add_subcommands``)."""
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


def add_subcommands(subparsers) -> None:
    """Add ``plan`` (the paper's experiments: Figs. 4-7) to an argparse subparsers object."""
    from logpush_env.cli import _positive_int  # imported here: logpush_env.cli imports this module
    cmd = subparsers.add_parser("plan", help="contact-implicit trajectory optimization: the paper's experiments")
    cmd.add_argument("--horizon", type=_positive_int, default=60, help="steps, rotation-free push-T")
    cmd.add_argument("--rotation-horizon", type=_positive_int, default=80, help="steps, push-T with rotation")
    cmd.add_argument("--out", default="logpush_out/plan")
    cmd.set_defaults(func=run_plan)
