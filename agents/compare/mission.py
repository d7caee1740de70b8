"""``logpush mission``: what the project is for, on its built-in default.  The three planners
(IPOPT MPC, iLQR MPC, MPPI) and the stored learners (``models/``) push the T on the first
few tasks of the push-T test suite at the env's rho, in this process; the table is printed
and the side-by-side picture and GIF are written (``logpush compare`` with a short task
list and no rho sweep: its other options give the full comparison).

``logpush mission --world gym-pusht``: the same in gym-pusht, through the bridge, on its
first seeded episodes: the planners planning on the calibrated ``pusht_gym`` model with the
precision cost (they read the mapped state), the learners trained on ``pusht_gym`` reading
only gym-pusht's observation; the table has LeRobot's metrics, and the picture and GIF are
gym-pusht's own frames."""
from __future__ import annotations

import os

from ..models import installed
from .compare import compare
from .method_names import METHOD_NAMES

MISSION_TASKS = 3
# left out: the learners stored for pusht_gym only (the gym-pusht mission's) or not at all (shac 128 copies)
NOT_STORED_FOR_PUSHT = ("dagger student gym pixels", "shac 128 copies", "shac 16M", "shac 16M, margin",
                        "shac 16M, margin, randomised", "shac 16M, margin, chosen at 0.97",
                        "shac 16M, margin, chosen on drawn models", "shac 16M, tracking, chosen near-hard",
                        "shac 16M, tracking, surrogate step", "shac 16M, tracking, chosen near-hard, seeds 5-9",
                        "shac 16M, margin, chosen near-hard", "shac 16M, margin, chosen near-hard, seeds 5-9",
                        "student of shac best",
                        "student of shac best, randomised", "student of shac best, noise", "pixel student of shac best",
                        "pixel student of near-hard shac, randomised",
                        "student of shac selected, randomised", "student of near-hard shac, randomised", "student of ilqr",
                        "pixel student of ilqr",
                        "pose reader + selected student", "pose reader + near-hard student", "keypoint reader + selected student",
                        "keypoint reader + near-hard student")
MISSION_METHODS = tuple(n for n in METHOD_NAMES if n not in ("planner open-loop", "ppo+curriculum", "sac+curriculum",
                                                              "global planner")  # its search per task: on request (--methods)
                        + NOT_STORED_FOR_PUSHT)
WORLD_MISSION_METHODS = ("planner MPC", "iLQR MPC", "MPPI", "ppo", "ppo compiled", "shac 16M, margin, chosen near-hard",
                         "student of near-hard shac, randomised", "pixel student of near-hard shac, randomised",
                         "pose reader + near-hard student", "keypoint reader + near-hard student")  # stored for pusht_gym:
# SHAC and its students from the sweep chosen near-hard
PRECISION_COST = {"w_position": 30, "w_angle": 30}  # the planners' cost in gym-pusht (docs/gym_pusht.md)
WORLDS = ("logpush", "gym-pusht")
MISSION_WORKERS = 4  # at most: worker processes side by side (each imports and compiles anew)


def mission(tasks: int = MISSION_TASKS, out=None, models=None, progress: bool = True,
            iterate: str = "chosen", world: str = "logpush", methods=None, executor: str = "processes",
            workers: int | None = None) -> dict:
    """``compare`` on push-T with ``MISSION_METHODS`` (``world`` gym-pusht: on ``pusht_gym``
    with ``WORLD_MISSION_METHODS``; ``methods``: others) on ``tasks`` test tasks (or
    gym-pusht episodes) at the preset's rho only (the stored learners: their chosen
    iterate, or ``iterate`` ``last``), its jobs on ``workers`` spawned processes (default: the
    cores, at most ``MISSION_WORKERS``; ``executor`` local: in this process); prints its
    summary table and returns the files written.  ``models``: the stored models' folder
    (default ``./models``, else the checkout's); a learner whose extra is not installed is
    skipped with a line naming it."""
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; choose one of {list(WORLDS)}")
    in_world = world == "gym-pusht"
    if in_world and not installed("gym_pusht"):
        raise ValueError("--world gym-pusht needs the `gym` extra (gym-pusht not installed): pip install -e '.[gym]'")
    out = out or ("logpush_out/mission_gym_pusht" if in_world else "logpush_out/mission")
    result = compare("pusht_gym" if in_world else "pusht", out=out, models=models, tasks=tasks, sweep=(),
                     methods=methods or (WORLD_MISSION_METHODS if in_world else MISSION_METHODS), progress=progress,
                     iterate=iterate, world=world, planner_options=PRECISION_COST if in_world else None,
                     executor=executor, workers=workers or min(os.cpu_count() or 1, MISSION_WORKERS))
    files = result["files"]
    with open(files["summary_md"]) as f:
        print(f.read())
    return {"tasks": tasks, "world": world,
            "files": {k: files[k] for k in ("summary_md", "side_by_side", "side_by_side_gif") if k in files}}


def add_subcommands(subparsers) -> None:
    """Add ``mission`` to an argparse subparsers object."""
    cmd = subparsers.add_parser("mission", help="planners and stored learners on a few push-T test tasks: "
                                                "table, side-by-side picture and GIF")
    cmd.add_argument("--tasks", type=int, default=MISSION_TASKS,
                     help=f"first tasks of the test suite, or gym-pusht episodes ({MISSION_TASKS})")
    cmd.add_argument("--world", default="logpush", choices=WORLDS,
                     help="logpush (push-T's test tasks) or gym-pusht (its seeded episodes, through the bridge)")
    cmd.add_argument("--methods", nargs="+", default=None, help="a subset of the mission's methods (all)")
    cmd.add_argument("--out", default=None, help="logpush_out/mission (gym-pusht: logpush_out/mission_gym_pusht)")
    cmd.add_argument("--models", default=None,
                     help="stored `logpush train` outputs (./models, else the checkout's models/)")
    cmd.add_argument("--no-progress", action="store_true")
    cmd.add_argument("--executor", default="processes", choices=("local", "processes"),
                     help="processes (spawned worker processes side by side) or local (one job after another, in "
                          "this process)")
    cmd.add_argument("--workers", type=int, default=None,
                     help=f"--executor processes: worker processes (the cores, at most {MISSION_WORKERS})")
    from ..evaluation.runs import add_iterate_option

    add_iterate_option(cmd, "every stored learner")
    cmd.set_defaults(func=lambda args: mission(args.tasks, args.out, args.models, not args.no_progress, args.iterate,
                                               args.world, args.methods, args.executor, args.workers))
