"""``logpush mission``: what the project is for, on its built-in default.  The three planners
(IPOPT MPC, iLQR MPC, MPPI) and the stored learners (``models/``) push the T on the first
few tasks of the push-T test suite at the env's rho, in this process; the table is printed
and the side-by-side picture and GIF are written (``logpush compare`` with a short task
list and no rho sweep: its other options give the full comparison)."""
from __future__ import annotations

from .compare import METHOD_NAMES, compare

MISSION_TASKS = 3
MISSION_METHODS = tuple(n for n in METHOD_NAMES if n not in ("planner open-loop", "ppo+curriculum", "sac+curriculum",
                                                             "dagger student gym pixels"))  # that one: for gym-pusht


def mission(tasks: int = MISSION_TASKS, out="logpush_out/mission", models="models", progress: bool = True,
            iterate: str = "chosen") -> dict:
    """``compare`` on push-T with ``MISSION_METHODS`` on ``tasks`` test tasks at the preset's
    rho only (the stored learners: their chosen iterate, or ``iterate`` ``last``); prints its
    summary table and returns the files written."""
    result = compare("pusht", out=out, models=models, tasks=tasks, sweep=(), methods=MISSION_METHODS,
                     progress=progress, iterate=iterate)
    files = result["files"]
    with open(files["summary_md"]) as f:
        print(f.read())
    return {"tasks": tasks, "files": {k: files[k] for k in ("summary_md", "side_by_side", "side_by_side_gif") if k in files}}


def add_subcommands(subparsers) -> None:
    """Add ``mission`` to an argparse subparsers object."""
    cmd = subparsers.add_parser("mission", help="planners and stored learners on a few push-T test tasks: "
                                                "table, side-by-side picture and GIF")
    cmd.add_argument("--tasks", type=int, default=MISSION_TASKS, help=f"first tasks of the test suite ({MISSION_TASKS})")
    cmd.add_argument("--out", default="logpush_out/mission")
    cmd.add_argument("--models", default="models", help="stored `logpush train` outputs")
    cmd.add_argument("--no-progress", action="store_true")
    from ..cli import add_iterate_option

    add_iterate_option(cmd, "every stored learner")
    cmd.set_defaults(func=lambda args: mission(args.tasks, args.out, args.models, not args.no_progress, args.iterate))
