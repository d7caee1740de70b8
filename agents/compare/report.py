"""``logpush report``: the README's headline table, made from the stored comparison files.

The table has one row per method of the push-T comparison and a column per stored
comparison in ``SOURCES`` (LogPush's own push-T, gym-pusht with the ``pusht`` model and the
stored learners, gym-pusht with the calibrated ``pusht_gym`` model and the learners trained
on it), each cell the method's success rate with its 95% interval (IQM over seeds for a
sweep), plus each row's compute.  ``logpush report`` rewrites the block between
``BEGIN`` and ``END`` in the README; ``logpush report --check`` fails (exit 2) when the
committed block differs from the files, as the test suite does.
"""
from __future__ import annotations

import csv
from pathlib import Path

from .style import display_name

BEGIN, END = "<!-- headline table: made by `logpush report` -->", "<!-- end of headline table -->"
SOURCES = (  # (column title, summary.csv under docs/compare)
    ("LogPush push-T, 100 test tasks, rho 1e-4", "pusht"),
    ("gym-pusht, 100 episodes: `pusht` model, `pusht` learners", "gym_pusht"),
    ("gym-pusht, 100 episodes: calibrated `pusht_gym` model (planners: precision cost) and learners",
     "gym_pusht_calibrated"),
)


def read_summary(path: Path) -> dict:
    """method -> summary row of a comparison's ``summary.csv`` (empty when there is none)."""
    if not path.is_file():
        return {}
    with path.open(newline="") as f:
        return {row["method"]: row for row in csv.DictReader(f)}


def compute(row: dict) -> str:
    """A row's compute: planning s per task for a planner, else training (and demonstrations) s."""
    if row.get("planning_s_per_task"):
        return f"{float(row['planning_s_per_task']):.1f} s per task"
    if row.get("training_s"):
        return f"{float(row['training_s']):,.0f} s"
    return "-"


def cell(row) -> str:
    if row is None:
        return "-"
    runs = f", {row['runs']} seeds" if row.get("runs") else ""
    reward = f", max reward {float(row['max_reward_mean']):.3f}" if row.get("max_reward_mean") else ""
    return f"{row['success_ci']}{runs}{reward}"


def headline_table(docs="docs/compare") -> str:
    """The markdown table of every method in any of the SOURCES' summary.csv files."""
    tables = [read_summary(Path(docs) / name / "summary.csv") for _, name in SOURCES]
    methods = list(dict.fromkeys(m for table in tables for m in table))
    lines = ["| method | " + " | ".join(title for title, _ in SOURCES)
             + " | compute: planning per task, or training (imitation: + its demonstrations' planning) |",
             "|---|" + "---|" * (len(SOURCES) + 1)]
    for method in methods:
        first = next(t[method] for t in tables if method in t)
        lines.append(f"| {display_name(method)} | " + " | ".join(cell(t.get(method)) for t in tables)
                     + f" | {compute(first)} |")
    return "\n".join(lines) + "\n"


def replace_block(text: str, table: str) -> str:
    """``text`` with the block between BEGIN and END replaced by ``table``."""
    if BEGIN not in text or END not in text:
        raise ValueError(f"the README has no headline block (the lines {BEGIN!r} and {END!r})")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{table}{END}{tail}"


def report(readme="README.md", docs="docs/compare", check: bool = False) -> dict:
    """Rewrite (or with ``check`` only compare) the README's headline table from the stored files."""
    path = Path(readme)
    text = path.read_text()
    table = headline_table(docs)
    new = replace_block(text, table)
    if check:
        if new != text:
            raise ValueError(f"the headline table in {str(path)!r} differs from the files under {docs!r}: "
                             f"run `logpush report`")
        return {"readme": str(path), "up_to_date": True}
    path.write_text(new)
    return {"readme": str(path), "rows": table.count("\n") - 2}


def _run(args) -> dict:
    return report(args.readme, args.docs, args.check)


def add_subcommands(subparsers) -> None:
    """Add ``report`` to an argparse subparsers object."""
    cmd = subparsers.add_parser("report", help="the README's headline table from the stored comparison files")
    cmd.add_argument("--readme", default="README.md")
    cmd.add_argument("--docs", default="docs/compare", help="the folder of the stored comparisons")
    cmd.add_argument("--check", action="store_true", help="only check that the README's table matches the files")
    cmd.set_defaults(func=_run)
