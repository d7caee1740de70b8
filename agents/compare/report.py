"""``logpush report``: the README's headline table, made from the stored comparison files.

The table has one row per method of the push-T comparison and a column per stored
comparison in ``SOURCES`` (LogPush's own push-T, gym-pusht with the ``pusht`` model and the
stored learners, gym-pusht with the calibrated ``pusht_gym`` model and the learners trained
on it), each cell the method's success rate with its 95% interval (IQM over seeds for a
sweep), plus each row's compute.  ``logpush report`` rewrites the block between
``BEGIN`` and ``END`` in the README, and the same table of the methods that imitate the SHAC
teacher (``TEACHER_NAMES``) between ``TEACHER_BEGIN`` and ``TEACHER_END`` in
docs/imitation.md; ``logpush report --check`` fails (exit 2) when a committed block differs
from the files, as the test suite does.
"""
from __future__ import annotations

import csv
from pathlib import Path

from .style import display_name

BEGIN, END = "<!-- headline table: made by `logpush report` -->", "<!-- end of headline table -->"
TEACHER_BEGIN = "<!-- teacher imitation table: made by `logpush report` -->"
TEACHER_END = "<!-- end of teacher imitation table -->"
SOURCES = (  # (column title, summary.csv under docs/compare)
    ("LogPush push-T, 100 test tasks, rho 1e-4", "pusht"),
    ("gym-pusht, 100 episodes: `pusht` model, `pusht` learners (last iterate; adapter read `info`)", "gym_pusht"),
    ("gym-pusht, 100 episodes: calibrated `pusht_gym` model (planners: precision cost) and learners (last iterate; "
     "adapter read `info`)", "gym_pusht_calibrated"),
    ("gym-pusht, 500 held-out episodes (seeds 1000-1499), fair protocol: `pusht_gym` learners, chosen iterate, "
     "gym-pusht's own observation only", "gym_pusht_fair"),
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


def headline_table(docs="docs/compare", only=None) -> str:
    """The markdown table of every method in any of the SOURCES' summary.csv files (those in
    ``only``, when given); a comparison not stored (yet) has no column."""
    sources = [(title, name) for title, name in SOURCES if (Path(docs) / name / "summary.csv").is_file()]
    tables = [read_summary(Path(docs) / name / "summary.csv") for _, name in sources]
    methods = [m for m in dict.fromkeys(m for table in tables for m in table) if only is None or m in only]
    lines = ["| method | " + " | ".join(title for title, _ in sources)
             + " | compute: planning per task, or training (imitation: + its demonstrations' planning) |",
             "|---|" + "---|" * (len(sources) + 1)]
    for method in methods:
        first = next(t[method] for t in tables if method in t)
        lines.append(f"| {display_name(method)} | " + " | ".join(cell(t.get(method)) for t in tables)
                     + f" | {compute(first)} |")
    return "\n".join(lines) + "\n"


SWEEP_BEGIN, SWEEP_END = "<!-- sweep table: made by `logpush report` -->", "<!-- end of sweep table -->"
SWEEP_ORDER = ("box_ppo_none", "box_ppo_curriculum", "box_sac_none", "pusht_ppo_none", "pusht_ppo_curriculum",
               "pusht_sac_none", "pusht_norot_ppo_none", "pusht_norot_ppo_curriculum", "pusht_norot_sac_none",
               "pusht_ppo_none_10M", "box_ppo_pixels_none")  # the SB3 sweeps of models/, in the table's order


def setting(run: dict) -> str:
    """A sweep's setting from its first run.json: the algorithm, batch, network, observation."""
    hp = run["hyperparams"]
    width = "x".join(str(w) for w in hp["policy_kwargs"]["net_arch"])
    text = f"{run['algo'].upper()}, batch {hp['batch_size']}, {width}"
    if hp.get("gradient_steps"):
        text += f", {hp['gradient_steps']} updates per step"
    return text + (", 96x96 pixels" if run.get("obs_type") == "pixels" else "")


def sweep_table(models="models") -> str:
    """The markdown table of models/README.md: per stored SB3 sweep (``SWEEP_ORDER``) its
    seeds, env steps and training wall time per seed (run.json) and its test success per seed,
    IQM and mean with their intervals (summary.json)."""
    import json

    lines = ["| run | setting | seeds | env steps per seed | training wall s per seed, mean (range) | "
             "test success per seed | IQM [95% CI] | mean [95% CI] |", "|---|---|---|---|---|---|---|---|"]
    for name in SWEEP_ORDER:
        folder = Path(models) / name
        if not (folder / "summary.json").is_file():
            continue
        summary = json.loads((folder / "summary.json").read_text())
        runs = [json.loads((folder / f"seed_{k}" / "run.json").read_text()) for k in summary["seeds"]]
        walls = [r["wall_time_s"] for r in runs]
        steps = sorted({r["env_steps"] for r in runs})
        rate = summary["success_rate"]
        seeds = ", ".join(str(k) for k in summary["seeds"])
        lines.append(f"| {name} | {setting(runs[0])} | {seeds} | {', '.join(f'{n:,}' for n in steps)} | "
                     f"{sum(walls) / len(walls):,.0f} ({min(walls):,.0f}-{max(walls):,.0f}) | "
                     + ", ".join(f"{r['success_rate']:.2f}" for r in summary["per_seed"])
                     + f" | {rate['iqm']:.2f} [{rate['iqm_ci'][0]:.2f}, {rate['iqm_ci'][1]:.2f}] | "
                     f"{rate['mean']:.2f} [{rate['mean_ci'][0]:.2f}, {rate['mean_ci'][1]:.2f}] |")
    return "\n".join(lines) + "\n"


BOOTSTRAP_BEGIN, BOOTSTRAP_END = "<!-- bootstrap table: made by `logpush report` -->", "<!-- end of bootstrap table -->"


def bootstrap_table(path) -> str:
    """docs/calibration.md's table of the fit's spread, from ``bootstrap.json``
    (``logpush calibrate --bootstrap``): per parameter the preset's value, the resamples'
    min and max and their 5th and 95th percentiles."""
    import json

    spread = json.loads(Path(path).read_text())["spread"]
    lines = ["| parameter | preset | min | max | 5th - 95th percentile |", "|---|---:|---:|---:|---|"]
    lines += [f"| {name} | {v['preset']:.4g} | {v['min']:.4g} | {v['max']:.4g} | {v['p5']:.4g} - {v['p95']:.4g} |"
              for name, v in spread.items()]
    return "\n".join(lines) + "\n"


def replace_block(text: str, table: str, begin: str = BEGIN, end: str = END) -> str:
    """``text`` with the block between ``begin`` and ``end`` replaced by ``table``."""
    if begin not in text or end not in text:
        raise ValueError(f"the file has no generated block (the lines {begin!r} and {end!r})")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{table}{end}{tail}"


def report(readme="README.md", docs="docs/compare", check: bool = False, imitation=None, models=None,
           calibration=None) -> dict:
    """Rewrite (or with ``check`` only compare) the README's headline table and, when
    ``imitation`` (a path) is given, its teacher imitation table, and when ``models`` (a
    folder) is given, its README's sweep table, and when ``calibration`` (the page) is given,
    its bootstrap table (from the page's ``calibration/bootstrap.json``), from the stored files."""
    from .compare import TEACHER_NAMES

    blocks = [(Path(readme), headline_table(docs), BEGIN, END)]
    if imitation is not None:
        blocks.append((Path(imitation), headline_table(docs, TEACHER_NAMES), TEACHER_BEGIN, TEACHER_END))
    if models is not None:
        blocks.append((Path(models) / "README.md", sweep_table(models), SWEEP_BEGIN, SWEEP_END))
    if calibration is not None:
        page = Path(calibration)
        blocks.append((page, bootstrap_table(page.parent / "calibration" / "bootstrap.json"), BOOTSTRAP_BEGIN,
                       BOOTSTRAP_END))
    rows = {}
    for path, table, begin, end in blocks:
        text = path.read_text()
        new = replace_block(text, table, begin, end)
        if check and new != text:
            raise ValueError(f"the generated table in {str(path)!r} differs from the files under {str(docs)!r}: "
                             f"run `logpush report`")
        if not check:
            path.write_text(new)
        rows[str(path)] = table.count("\n") - 2
    return {"readme": str(readme), "up_to_date": True} if check else {"rows": rows}


def _run(args) -> dict:
    return report(args.readme, args.docs, args.check, args.imitation, args.models, args.calibration)


def add_subcommands(subparsers) -> None:
    """Add ``report`` to an argparse subparsers object."""
    cmd = subparsers.add_parser("report", help="the README's headline table from the stored comparison files")
    cmd.add_argument("--readme", default="README.md")
    cmd.add_argument("--imitation", default="docs/imitation.md", help="the page with the teacher imitation table")
    cmd.add_argument("--docs", default="docs/compare", help="the folder of the stored comparisons")
    cmd.add_argument("--models", default="models", help="the stored models (their README's sweep table)")
    cmd.add_argument("--calibration", default="docs/calibration.md", help="the page with the fit's bootstrap table")
    cmd.add_argument("--check", action="store_true", help="only check that the README's table matches the files")
    cmd.set_defaults(func=_run)
