"""The planning-vs-learning race: success against env steps and against training seconds for
the stored learners (each over its seeds, with a 95% bootstrap interval of the mean), the
planners as points at their planning seconds per task, and one table.

    logpush race [--preset pusht|pusht_gym] [--models DIR] [--out DIR]

The curves are each run's ``evaluations.csv`` (the validation split, on the model its
``best/`` is chosen on: near-hard for the ``pusht_gym`` sweeps that say so); the table's last
column is the held-out score of the stored comparison (``docs/compare/<preset>`` on LogPush's
test split, ``docs/compare/gym_pusht_fair`` in gym-pusht under the fair protocol), where it
holds the method.  Training seconds are wall seconds on the machine that trained (a 2-core CPU
here), evaluations included.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..evaluation.curves import read_runs
from ..evaluation.figures import save_figure
from ..evaluation.runs import seed_dirs
from ..evaluation.statistics import interval_estimates
from .doc_tables import markdown_table, read_summary
from .style import display_name, style

LEARNERS = {  # preset -> (method, stored sweep under --models)
    "pusht": (("shac", "pusht_shac"), ("ppo compiled", "pusht_ppo_rejax"), ("ppo 10M", "pusht_ppo_none_10M"),
              ("ppo", "pusht_ppo_none"), ("sac compiled", "pusht_sac_rejax"), ("sac", "pusht_sac_none")),
    "pusht_gym": (("shac 16M, margin, chosen near-hard", "pusht_gym_shac_16M_margin_hard"),
                  ("ppo compiled", "pusht_gym_ppo_rejax"), ("ppo", "pusht_gym_ppo_none")),
}
HELD_OUT = {"pusht": ("docs/compare/pusht", "LogPush test split, 100 tasks"),
            "pusht_gym": ("docs/compare/gym_pusht_fair", "gym-pusht, 500 held-out episodes, fair protocol")}
PLANNERS = ("planner MPC", "iLQR MPC", "MPPI")
AXES = (("timesteps", "env steps"), ("wall_time_s", "training seconds (wall, 2-core CPU)"))
GRID = 40  # points of the common grid the seeds' curves are read at


def seed_curves(folder: Path, x: str) -> list:
    """Each seed's (x, validation success) arrays of the sweep in ``folder``."""
    return [(np.array([float(r[x]) for r in rows]), np.array([float(r["success_rate"]) for r in rows]))
            for _, rows in read_runs([folder])[0] if rows]


def band(curves) -> tuple:
    """A log grid from the first evaluation of any seed to the shortest seed's end, the seeds'
    mean success on it (0 before a seed's first evaluation, linear between evaluations) and
    its 95% bootstrap interval over seeds (low, high)."""
    grid = np.geomspace(min(c[0][0] for c in curves), min(c[0][-1] for c in curves), GRID)
    at = np.stack([np.interp(grid, xs, ys, left=0.0) for xs, ys in curves])  # (seeds, GRID)
    stats = [interval_estimates({"x": at[:, j]}, reps=500)["x"] for j in range(GRID)]
    return grid, at.mean(axis=0), np.array([s["mean_ci"] for s in stats]).T


def stored_learners(preset: str, models: Path) -> list:
    """(method, folder) of ``preset``'s learners whose sweeps are stored under ``models``."""
    return [(name, models / folder) for name, folder in LEARNERS[preset] if seed_dirs(models / folder)]


def race_rows(preset: str, models: Path, root: Path) -> list:
    """One row per stored learner and planner: compute, end of curve, held-out score."""
    from .doc_tables import read_json

    held = read_summary(root / HELD_OUT[preset][0] / "summary.csv")
    rows = []
    for name, folder in stored_learners(preset, models):
        runs = [read_json(d / "run.json") for d in seed_dirs(folder)]
        ends = np.array([c[1][-1] for c in seed_curves(folder, "timesteps")])
        ci = interval_estimates({"x": ends}, reps=2000)["x"]["mean_ci"]
        steps, seconds = np.mean([r["env_steps"] for r in runs]), np.mean([r["wall_time_s"] for r in runs])
        rows.append({"method": name, "library": runs[0].get("backend", "sb3" if runs[0]["algo"] in ("ppo", "sac")
                                                                  else "jax"),
                     "seeds": len(runs), "env_steps": steps, "training_s": seconds,
                     "steps_per_s": np.mean([r["env_steps"] / r["wall_time_s"] for r in runs]),
                     "validation_end": float(ends.mean()), "validation_ci": ci,
                     "held_out": held[name]["success_ci"] if name in held else "-", "folder": folder.name})
    for name in (p for p in PLANNERS if p in held):
        rows.append({"method": name, "library": "planner", "seeds": None, "env_steps": None,
                     "training_s": float(held[name]["planning_s_per_task"]), "steps_per_s": None,
                     "validation_end": None, "validation_ci": None, "held_out": held[name]["success_ci"],
                     "folder": None})
    return rows


def plot_race(preset: str, models: Path, rows: list, path) -> Path:
    """Two panels: validation success against env steps, and against training seconds with
    the planners at their planning seconds per task (their held-out success)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    for (x, label), ax in zip(AXES, axes):
        for name, folder in stored_learners(preset, models):
            curves = seed_curves(folder, x)
            grid, mean, (low, high) = band(curves)
            kw = style(name)
            ax.plot(grid, mean, color=kw["color"], lw=2, label=f"{display_name(name)} ({len(curves)} seed{'s' if len(curves) > 1 else ''})")
            ax.fill_between(grid, low, high, color=kw["color"], alpha=0.2, lw=0)
        if x == "wall_time_s":
            for row in (r for r in rows if r["library"] == "planner"):
                held = float(row["held_out"].split()[0])
                ax.scatter([row["training_s"]], [held], s=50, zorder=3, label=f"{display_name(row['method'])} "
                           "(planning s per task; held-out)", **style(row["method"]))
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("validation success (mean over seeds, 95% CI)")
    axes[1].legend(fontsize=7, loc="center left", framealpha=0.9)
    fig.suptitle(f"The race on {preset}: learners' validation curves, planners' held-out success", fontsize=10)
    return save_figure(fig, path)


def race_table(rows: list, held_title: str) -> str:
    def number(value, fmt):
        return "-" if value is None else format(value, fmt)

    columns = [("method", lambda r: display_name(r["method"])), ("library", lambda r: r["library"]),
               ("seeds", lambda r: number(r["seeds"], "d")),
               ("env steps per seed", lambda r: number(r["env_steps"], ",.0f")),
               ("training s per seed (planners: planning s per task)", lambda r: number(r["training_s"], ",.0f")),
               ("env steps/s while training", lambda r: number(r["steps_per_s"], ",.0f")),
               ("validation success at the end, mean [95% CI]",
                lambda r: "-" if r["validation_end"] is None else
                f"{r['validation_end']:.2f} [{r['validation_ci'][0]:.2f}, {r['validation_ci'][1]:.2f}]"),
               (held_title, lambda r: r["held_out"])]
    return markdown_table(columns, rows)


def race_markdown(root=".", preset: str = "pusht") -> str:
    """``logpush report``'s block: the race table of ``preset`` from the files under ``root``."""
    return race_table(race_rows(preset, Path(root) / "models", Path(root)), HELD_OUT[preset][1])


def race_figure(root, path, preset: str = "pusht") -> Path:
    """``logpush report``'s figure: the race of ``preset`` from the files under ``root``."""
    models = Path(root) / "models"
    return plot_race(preset, models, race_rows(preset, models, Path(root)), path)


def race(preset: str = "pusht", models=None, out=None, root=".") -> dict:
    """Write ``race.png``, ``race.csv`` and ``race.md`` for ``preset`` into ``out``."""
    if preset not in LEARNERS:
        raise ValueError(f"unknown preset {preset!r} for the race; choose one of {sorted(LEARNERS)}")
    root = Path(root)
    models = Path(models) if models is not None else root / "models"
    out = Path(out) if out is not None else Path("logpush_out/race") / preset
    out.mkdir(parents=True, exist_ok=True)
    rows = race_rows(preset, models, root)
    if not any(r["library"] != "planner" for r in rows):
        looked = [folder for _, folder in LEARNERS[preset]]
        raise ValueError(f"no stored learner of {preset} under {str(models)!r} (looked for {looked})")
    plot_race(preset, models, rows, out / "race.png")
    table = race_table(rows, HELD_OUT[preset][1])
    (out / "race.md").write_text(table + "\n")
    with (out / "race.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(table)
    return {"preset": preset, "out": str(out), "methods": [r["method"] for r in rows]}


def _run(args) -> dict:
    return race(args.preset, args.models, args.out)


def add_subcommands(subparsers) -> None:
    cmd = subparsers.add_parser("race", help="success against env steps and training seconds: the stored learners "
                                             "over seeds, the planners at their planning time")
    cmd.add_argument("--preset", default="pusht", choices=sorted(LEARNERS))
    cmd.add_argument("--models", default=None, help="the stored `logpush train` outputs (./models)")
    cmd.add_argument("--out", default=None, help="output directory (logpush_out/race/<preset>)")
    cmd.set_defaults(func=_run)
