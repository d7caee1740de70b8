"""The results tables of the README, docs/ and models/README.md, each made from the stored files it quotes.

Every ``*_table(root, ...)`` returns a markdown table made from the files under the repository
folder ``root`` (docs/compare/*/, models/*/, docs/gym_pusht/, ...); ``logpush report``
(``report.py``) writes each between its page's markers.  Imports nothing heavy at module level
(no JAX: the method names come from ``method_names``).
"""
from __future__ import annotations

import csv
import functools
import json
import statistics
from operator import itemgetter
from pathlib import Path

from ..evaluation.figures import save_figure
from ..imitation.demo_scaling import (ACTING_DIR, EVAL_DIR, SOURCES as DEMO_SOURCES, acting_rows, acting_table, scaling_figure,
                                      scaling_rows, scaling_table as demo_table)
from ..teaching.teacher_study import AUGMENT_VARIANTS, SELECT_DIR, study_figure, study_rows, study_table
from .method_names import TEACHER_NAMES
from .style import display_name

COMPARE = Path("docs/compare")
MODELS = Path("models")


def read_csv(path) -> list:
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


def read_json(path):
    return json.loads(Path(path).read_text())


def read_summary(path: Path) -> dict:
    """method -> summary row of a comparison's ``summary.csv`` (empty when there is none)."""
    return {row["method"]: row for row in read_csv(path)} if Path(path).is_file() else {}


def pivot(rows, index, column) -> dict:
    """``index(row)`` -> ``column(row)`` -> row, in the rows' order."""
    table = {}
    for row in rows:
        table.setdefault(index(row), {})[column(row)] = row
    return table


def markdown_table(columns, rows, rule=None) -> str:
    """The markdown table of ``rows``: per (title, cell) of ``columns`` a column headed ``title``
    whose entries are ``cell(row)``; ``rule``: the cells of the rule line (default ``---``)."""
    lines = ["| " + " | ".join(title for title, _ in columns) + " |",
             "|" + "|".join(rule or ["---"] * len(columns)) + "|"]
    lines += ["| " + " | ".join(cell(row) for _, cell in columns) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def number(value, fmt: str) -> str:
    """``value`` (a number or its text) formatted by ``fmt``; "-" when there is none."""
    return "-" if value in (None, "") else format(float(value), fmt)


def field(title: str, key: str, fmt: str):
    """The column ``title`` of each row's ``key`` formatted by ``fmt``."""
    return title, lambda row: number(row.get(key), fmt)


def exponent(value) -> str:
    """``value`` as 1e-4, 3.4e-5, 1.2e5: two significant digits."""
    mantissa, power = f"{float(value):.1e}".split("e")
    return f"{mantissa.rstrip('0').rstrip('.')}e{int(power)}"


def short(value) -> str:
    """Two significant digits below 10, one decimal to 100, none to 1e4: 0.052, 3.5, 10.5, 233, 1.2e5, 3.1e-5."""
    x = float(value)
    if x != 0 and not 1e-3 <= abs(x) < 1e4:
        return exponent(x)
    return f"{x:.2g}" if abs(x) < 10 else f"{x:.1f}" if abs(x) < 100 else f"{x:.0f}"


def interval(point, ci) -> str:
    """``"0.95 [0.90, 1.00]"``."""
    from ..evaluation.statistics import format_interval

    return format_interval(float(point), [float(c) for c in ci])


def episodes_interval(successes) -> str:
    """The success rate over episodes with its 95% bootstrap interval over them (as ``compare``)."""
    from ..evaluation.statistics import interval_estimates

    estimate = interval_estimates({"episodes": [[float(s)] for s in successes]})["episodes"]
    return interval(estimate["mean"], estimate["mean_ci"])


METHOD = ("method", lambda row: display_name(row["method"]))


# -- the README's headline table and its teacher part (docs/imitation.md) ---------------------------

SOURCES = (  # (column title, summary.csv under docs/compare)
    ("LogPush push-T, 100 test tasks, rho 1e-4", "pusht"),
    ("gym-pusht, 100 episodes: `pusht` model, `pusht` learners (last iterate; adapter read `info`)", "gym_pusht"),
    ("gym-pusht, 100 episodes: calibrated `pusht_gym` model (planners: precision cost) and learners (last iterate; "
     "adapter read `info`)", "gym_pusht_calibrated"),
    ("gym-pusht, 500 held-out episodes (seeds 1000-1499), fair protocol: `pusht_gym` learners, chosen iterate, "
     "gym-pusht's own observation only", "gym_pusht_fair"),
)


README_SOURCES = ("pusht", "gym_pusht_fair", "hard")  # the README's columns: LogPush's test split, gym-pusht held out,
# the hard suite (hard_summary)
README_METHODS = ("planner MPC", "iLQR MPC", "MPPI", "global planner", "ppo", "ppo 10M", "ppo compiled", "sac",
                  "sac compiled", "shac",
                  "shac 16M, margin, chosen near-hard", "diffusion", "dagger student",
                  "student of shac selected, randomised", "student of near-hard shac, randomised", "pixel student of shac best",
                  "pixel student of near-hard shac, randomised", "pose reader + near-hard student",
                  "keypoint reader + selected student")  # the README's rows


def headline_compute(row: dict) -> str:
    """A row's compute: planning s per task for a planner, else training (and demonstrations) s."""
    if row.get("planning_s_per_task"):
        return f"{float(row['planning_s_per_task']):.1f} s per task"
    if row.get("training_s"):
        return f"{float(row['training_s']):,.0f} s"
    return "-"


def headline_cell(row) -> str:
    if row is None:
        return "-"
    runs = f", {row['runs']} seeds" if row.get("runs") else ""
    reward = f", max reward {float(row['max_reward_mean']):.3f}" if row.get("max_reward_mean") else ""
    return f"{row['success_ci']}{runs}{reward}"


def headline_table(root=".", only=None, names=None) -> str:
    """Every method in any of the SOURCES' summary.csv files (those in ``only``, when given; the
    SOURCES named in ``names``, when given): its success in each, and its compute; a
    comparison not stored (yet) has no column."""
    sources = [(title, Path(root) / COMPARE / name / "summary.csv") for title, name in SOURCES
               if names is None or name in names]
    sources = [(title, read_summary(path)) for title, path in sources if path.is_file()]
    if (names is None or "hard" in names) and (Path(root) / HARD_PLANNERS).is_file():
        sources.append((HARD_TITLE, hard_summary(root)))
    methods = [m for m in dict.fromkeys(m for _, table in sources for m in table) if only is None or m in only]
    columns = [("method", display_name)]
    columns += [(title, lambda m, table=table: headline_cell(table.get(m))) for title, table in sources]
    columns += [("compute: planning per task, or training (imitation: + its demonstrations' planning)",
                 lambda m: headline_compute(next(table[m] for _, table in sources if m in table)))]
    return markdown_table(columns, methods)


def teacher_table(root=".") -> str:
    """The headline table of the methods that imitate the SHAC teacher (compare.py's ``TEACHER_NAMES``)."""
    return headline_table(root, TEACHER_NAMES)


# -- stored sweeps (models/README.md, docs/first_order.md, docs/rl.md, docs/gym_pusht.md) -------------

SWEEP_ORDER = ("box_ppo_none", "box_ppo_curriculum", "box_sac_none", "pusht_ppo_none", "pusht_ppo_curriculum",
               "pusht_sac_none", "pusht_norot_ppo_none", "pusht_norot_ppo_curriculum", "pusht_norot_sac_none",
               "pusht_ppo_none_10M", "box_ppo_pixels_none")  # the SB3 sweeps of models/, in the table's order
SHAC_SWEEPS = ("box_shac", "pusht_norot_shac", "pusht_norot_shac_6M", "pusht_shac")
COMPILED_SWEEPS = ("pusht_ppo_rejax", "pusht_ppo_rejax_noclip", "pusht_gym_ppo_rejax", "pusht_sac_rejax")
SMOOTHING_SWEEPS = tuple(f"box_ppo_rejax_{v}" for v in ("rho1e-2", "rho1e-3", "rho1e-4", "curriculum"))


def setting(run: dict) -> str:
    """A sweep's setting from its first run.json: SB3's algorithm, batch, network, observation;
    SHAC's copies, window, actor, wall penalty and rho curriculum."""
    hp = run["hyperparams"]
    if run["algo"] == "shac":
        text = f"SHAC, {hp['n_envs']} copies, window {hp['window']}, actor {'x'.join(map(str, hp['hidden']))}"
        text += f", wall penalty {hp['wall_penalty']:g}" if hp.get("wall_penalty") else ", no wall penalty"
        if run.get("curriculum"):
            cur = run["curriculum"]
            text += (f", rho {exponent(cur['start'])} -> {exponent(cur['end'])} over the first "
                     f"{cur['fraction']:.0%} of {run['timesteps_requested'] / 1e6:g}M steps")
        return text
    if run.get("backend") == "rejax":
        text = f"{run['algo'].upper()} compiled (rejax), {hp['n_envs']} copies, {'x'.join(map(str, hp['hidden']))}"
        if run["algo"] == "ppo":
            text += (f", {hp['num_steps']} steps x {hp['num_epochs']} epochs of {hp['num_minibatches']} minibatches"
                     f", gradient clip {hp['max_grad_norm']:g}")
        else:
            text += f", batch {hp['batch_size']}, {hp['num_epochs']} updates per step"
        cur = run.get("curriculum")
        return text + (f", rho {exponent(cur['start'])} -> {exponent(cur['end'])}" if cur else
                       f", rho {exponent(run['rho'])}")
    width = "x".join(str(w) for w in hp["policy_kwargs"]["net_arch"])
    text = f"{run['algo'].upper()}, batch {hp['batch_size']}, {width}"
    if hp.get("gradient_steps"):
        text += f", {hp['gradient_steps']} updates per step"
    return text + (", 96x96 pixels" if run.get("obs_type") == "pixels" else "")


def stored_sweep(root, name) -> dict:
    """A stored sweep's summary.json, with its ``name`` and its seeds' run.json (``runs``)."""
    folder = Path(root) / MODELS / name
    summary = read_json(folder / "summary.json")
    return {**summary, "name": name, "runs": [read_json(folder / f"seed_{k}" / "run.json") for k in summary["seeds"]]}


def per_seed(sweep: dict) -> str:
    return ", ".join(f"{r['success_rate']:.2f}" for r in sweep["per_seed"])


def walls(sweep: dict) -> str:
    times = [r["wall_time_s"] for r in sweep["runs"]]
    return f"{sum(times) / len(times):,.0f} ({min(times):,.0f}-{max(times):,.0f})"


IQM = ("IQM [95% CI]", lambda s: interval(s["success_rate"]["iqm"], s["success_rate"]["iqm_ci"]))
MEAN = ("mean [95% CI]", lambda s: interval(s["success_rate"]["mean"], s["success_rate"]["mean_ci"]))


def sweep_table(root=".", names=SWEEP_ORDER) -> str:
    """Per stored sweep of ``names`` (those with a summary.json): its setting, seeds, env steps and
    training wall time per seed (run.json) and its test success per seed, IQM and mean with their
    intervals (summary.json)."""
    sweeps = [stored_sweep(root, n) for n in names if (Path(root) / MODELS / n / "summary.json").is_file()]
    return markdown_table([
        ("run", itemgetter("name")), ("setting", lambda s: setting(s["runs"][0])),
        ("seeds", lambda s: ", ".join(str(k) for k in s["seeds"])),
        ("env steps per seed", lambda s: ", ".join(f"{n:,}" for n in sorted({r["env_steps"] for r in s["runs"]}))),
        ("training wall s per seed, mean (range)", walls), ("test success per seed", per_seed), IQM, MEAN,
    ], sweeps)


def seeds_table(root, name: str) -> str:
    """docs/rl.md's table of one sweep: its test success per seed (a column each), IQM and mean."""
    sweep = stored_sweep(root, name)
    columns = [("seed", lambda s: f"test success ({s['per_seed'][0]['n_tasks']} tasks, rho {exponent(s['rho'])})")]
    columns += [(str(k), lambda s, i=i: f"{s['per_seed'][i]['success_rate']:.2f}")
                for i, k in enumerate(sweep["seeds"])]
    return markdown_table(columns + [IQM, MEAN], [sweep])


def validation_table(root, name: str) -> str:
    """docs/first_order.md's table of a sweep's validation success per seed at each evaluation
    (evaluations.csv) and its test success (summary.json)."""
    sweep = stored_sweep(root, name)
    folder = Path(root) / MODELS / name
    rows = [(k, read_csv(folder / f"seed_{k}" / "evaluations.csv"), test)
            for k, test in zip(sweep["seeds"], sweep["per_seed"])]
    run = sweep["runs"][0]
    columns = [(f"seed (validation: {run['last_eval']['n_tasks']} tasks of {run['eval_suite']})", lambda r: str(r[0]))]
    columns += [(f"{int(e['timesteps']) / 1e6:.0f}M (rho {exponent(e['train_rho'])})",
                 lambda r, i=i: number(r[1][i]["success_rate"], ".2f")) for i, e in enumerate(rows[0][1])]
    columns += [(f"test ({sweep['per_seed'][0]['n_tasks']} tasks, rho {exponent(sweep['rho'])})",
                 lambda r: f"{r[2]['success_rate']:.2f}")]
    return markdown_table(columns, rows)


# -- stored comparisons (docs/compare.md, docs/gym_pusht.md, docs/imitation.md) ----------------------

def episode_successes(root, name: str, method: str) -> dict:
    """Training seed ('' for one model or a planner) -> successes of ``method`` over the episodes of
    the stored comparison ``name`` at its rho (results.csv)."""
    results = (Path(root) / COMPARE / name / "results.csv").resolve()
    stat = results.stat()
    return _successes_by_method(str(results), stat.st_mtime_ns, stat.st_size).get(method, {})


@functools.lru_cache(maxsize=8)
def _successes_by_method(results: str, mtime_ns: int, size: int) -> dict:
    """method -> training seed -> successes at the comparison's rho, read once per version of
    ``results`` (a results.csv; its modification time and size key the cache)."""
    rho = read_json(Path(results).with_name("run.json"))["settings"]["rhos"][0]
    table = {}
    for row in read_csv(results):
        if float(row["exec_rho"]) == rho:
            table.setdefault(row["method"], {}).setdefault(row["train_seed"], []).append(row["success"] == "True")
    return table


def comparison_compute(row: dict) -> str:
    """docs/compare.md's compute: planning per task, or training (a stored model's note: its
    demonstrations too) and the inference time per step."""
    if row["planning_s_per_task"]:
        return f"planning {float(row['planning_s_per_task']):.2f} s/task"
    if "; " in row["note"]:
        training = row["note"].split("; ", 1)[1]
    else:
        training = f"training {float(row['training_s']):,.0f} s, {int(row['training_env_steps']):,} steps"
    return f"{training}; {float(row['inference_us_per_step']):.0f} us/step"


def comparison_table(root, name: str, only=None) -> str:
    """docs/compare.md's table of the stored comparison ``name`` (its methods in ``only``, when
    given): success with its interval and the means of summary.csv, compute, and success at each
    other rho of its sweep (rho_sweep.csv)."""
    folder = Path(root) / COMPARE / name
    settings = read_json(folder / "run.json")["settings"]
    sweep = pivot(read_csv(folder / "rho_sweep.csv"), itemgetter("method"), lambda r: float(r["exec_rho"]))
    rhos = sorted({rho for cells in sweep.values() for rho in cells} - {settings["rhos"][0]})
    columns = [METHOD, (f"success at rho {exponent(settings['rhos'][0])}, {settings['tasks']} tasks [95% CI]",
                        itemgetter("success_ci")),
               field("runs", "runs", ".0f"), field("mean coverage", "final_coverage_mean", ".3f"),
               field("pos. error mm", "pos_error_mean_mm", ".1f"),
               field("angle error deg", "angle_error_mean_deg", ".1f"),
               field("steps to success", "steps_to_success_mean", ".0f"), ("compute", comparison_compute),
               ("CPU s in all", lambda r: f"{float(r['training_s'] or 0) + float(r['test_compute_s']):,.0f}")]
    columns += [(f"success at rho {exponent(rho)}, first {settings['sweep_tasks']} tasks",
                 lambda r, rho=rho: number(sweep[r["method"]][rho]["success_rate"], ".2f")) for rho in rhos]
    rows = [r for r in read_csv(folder / "summary.csv") if only is None or r["method"] in only]
    return markdown_table(columns, rows)


def gym_table(root, name: str, against=None) -> str:
    """docs/gym_pusht.md's table of the comparison ``name`` in gym-pusht: per method its success
    with its interval, seeds, LeRobot's avg max reward, final coverage, planning time, and its
    success in LogPush (``logpush_success``) or, with ``against``, in that gym-pusht comparison."""
    folder = Path(root) / COMPARE / name
    settings = read_json(folder / "run.json")["settings"]
    if against is None:
        beside = field("LogPush success (docs/compare/pusht)", "logpush_success", ".2f")
    else:
        other = read_summary(Path(root) / COMPARE / against / "summary.csv")
        preset = read_json(Path(root) / COMPARE / against / "run.json")["settings"]["preset"]
        beside = (f"in {against} (`{preset}` model)",
                  lambda r: number(other.get(r["method"], {}).get("success_rate"), ".2f"))
    return markdown_table([
        METHOD, (f"gym-pusht success [95% CI], {settings['tasks']} episodes", itemgetter("success_ci")),
        field("seeds", "runs", ".0f"), field("avg max reward", "max_reward_mean", ".3f"),
        field("final coverage", "final_coverage_mean", ".3f"),
        field("planning s per episode", "planning_s_per_task", ".1f"),
        beside], read_csv(folder / "summary.csv"))


GYM_SWEEPS = (("pusht_gym_shac", "gym_pusht_calibrated", "shac"), ("pusht_gym_shac", "gym_pusht_fair", "shac"),
              ("pusht_gym_shac_16M", "gym_pusht_fair", "shac 16M"),
              ("pusht_gym_shac_16M_margin", "gym_pusht_fair", "shac 16M, margin"),
              ("pusht_gym_shac_16M_margin_random", "gym_pusht_fair", "shac 16M, margin, randomised"),
              ("pusht_gym_shac_16M_margin_choice", "gym_pusht_fair", "shac 16M, margin, chosen at 0.97"),
              ("pusht_gym_shac_16M_margin_robust", "gym_pusht_fair", "shac 16M, margin, chosen on drawn models"),
              ("pusht_gym_shac_16M_track_hard", "gym_pusht_fair", "shac 16M, tracking, chosen near-hard"),
              ("pusht_gym_shac_16M_surrogate", "gym_pusht_fair", "shac 16M, tracking, surrogate step"),
              ("pusht_gym_shac_16M_track_hard_5-9", "gym_pusht_fair", "shac 16M, tracking, chosen near-hard, seeds 5-9"),
              ("pusht_gym_shac_16M_margin_hard", "gym_pusht_fair", "shac 16M, margin, chosen near-hard"),
              ("pusht_gym_shac_16M_margin_hard_5-9", "gym_pusht_fair", "shac 16M, margin, chosen near-hard, seeds 5-9"),
              ("pusht_gym_shac_rho3.4e-5", None, None),
              ("pusht_shac", "gym_pusht", "shac"))  # (SHAC sweep, the gym-pusht comparison that ran it, if one did, its method)


NEAR_HARD = "near_hard"  # a sweep's folder of `logpush evaluate --rho 1e-8 --substeps 8` (the near-hard check)


def gym_per_seed(root, sweep: dict, comparison: str, method: str) -> list:
    """The gym-pusht success of each of ``sweep``'s seeds in ``comparison`` (results.csv)."""
    seeds = episode_successes(root, comparison, method)
    return [sum(seeds[str(k)]) / len(seeds[str(k)]) for k in sweep["seeds"]]


def near_hard(root, name: str) -> dict | None:
    """The near-hard check's summary.json of the stored sweep ``name``, or None."""
    path = Path(root) / MODELS / name / NEAR_HARD / "summary.json"
    return read_json(path) if path.is_file() else None


def gym_sweep_table(root=".") -> str:
    """docs/gym_pusht.md's SHAC sweeps: gym-pusht success per seed (results.csv) and its IQM
    (summary.csv) in each comparison that ran the sweep, the LogPush test success per seed and
    IQM, and the near-hard check per seed (``NEAR_HARD``)."""
    rows = []
    for name, comparison, method in GYM_SWEEPS:
        if not (Path(root) / MODELS / name).is_dir():
            continue  # a sweep not stored (yet)
        sweep = stored_sweep(root, name)
        hard = near_hard(root, name)
        hard = "-" if hard is None else per_seed(hard)
        if comparison is None:
            rows.append((sweep, "-", "-", hard))
            continue
        gym = ", ".join(f"{value:.2f}" for value in gym_per_seed(root, sweep, comparison, method))
        rows.append((sweep, f"{gym} ({comparison})",
                     read_summary(Path(root) / COMPARE / comparison / "summary.csv")[method]["success_ci"], hard))
    return markdown_table([
        ("sweep", lambda r: f"`models/{r[0]['name']}`"), ("gym-pusht success per seed", itemgetter(1)),
        ("gym-pusht IQM [95% CI]", itemgetter(2)),
        ("LogPush test suite, per seed", lambda r: f"{per_seed(r[0])} (`{r[0]['suite']}`)"),
        ("LogPush IQM", lambda r: f"{r[0]['success_rate']['iqm']:.2f}"),
        ("near-hard check, per seed", itemgetter(3))], rows)


def transfer_points(root, comparison: str = "gym_pusht_fair") -> dict:
    """(LogPush test success, gym-pusht success in ``comparison``) per seed of every stored SHAC
    sweep that both ran, for the nominal model and the near-hard check."""
    points = {"LogPush test, nominal model": [], "LogPush test, near-hard check": []}
    for name, where, method in GYM_SWEEPS:
        hard = near_hard(root, name)
        if where != comparison or hard is None:
            continue
        sweep = stored_sweep(root, name)
        gym = gym_per_seed(root, sweep, comparison, method)
        points["LogPush test, nominal model"] += [(r["success_rate"], g) for r, g in zip(sweep["per_seed"], gym)]
        points["LogPush test, near-hard check"] += [(r["success_rate"], g) for r, g in zip(hard["per_seed"], gym)]
    return points


def near_hard_table(root=".") -> str:
    """docs/gym_pusht.md's table of how well LogPush's test success predicts gym-pusht's, per
    seed (``transfer_points``): the correlation and the mean absolute difference."""
    import numpy as np

    def row(item):
        x, y = np.array(item[1]).T
        return item[0], len(x), np.corrcoef(x, y)[0, 1], np.mean(np.abs(x - y))

    return markdown_table([
        ("predictor", itemgetter(0)), ("seeds", lambda r: str(r[1])),
        ("Pearson correlation with gym-pusht success per seed", lambda r: f"{r[2]:.2f}"),
        ("mean absolute difference", lambda r: f"{r[3]:.2f}")],
        [row(item) for item in transfer_points(root).items()], rule=["---", "---:", "---:", "---:"])


def near_hard_figure(root, path, comparison: str = "gym_pusht_fair") -> Path:
    """gym-pusht success (``comparison``) against LogPush's test success, nominal and under the
    near-hard check (``transfer_points``); saved at ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = transfer_points(root, comparison)
    fig, ax = plt.subplots(figsize=(4.6, 4.2))
    for (label, xy), marker in zip(points.items(), ("x", "o")):
        if xy:
            ax.scatter(*zip(*xy), marker=marker, label=label, alpha=0.8)
    ax.plot([0, 1], [0, 1], color="gray", linewidth=0.8, linestyle=":")
    ax.set(xlim=(-0.02, 1.02), ylim=(-0.02, 1.02), xlabel="success in LogPush (100 test tasks)",
           ylabel="success in gym-pusht (500 episodes, fair protocol)", title="SHAC seeds: what predicts the transfer")
    ax.legend(fontsize=7, loc="upper left")
    return save_figure(fig, path, dpi=120)


HELD_OUT = Path("docs/imitation_teacher/gym_pusht_100-199")
GYM_STUDENTS = (("pusht_gym_shac_seed_2", "shac", "2"), ("student_pusht_gym_state", "dagger student", ""),
                ("student_pusht_gymstyle_pixels", "dagger student gym pixels", ""))  # (folder, method, seed)


def held_out_table(root=".", comparison="gym_pusht_calibrated") -> str:
    """docs/imitation.md's gym-pusht table of the calibrated teacher and its students: success on
    the comparison's episodes (results.csv) and on the held-out ones (HELD_OUT's episodes.csv)."""
    settings = read_json(Path(root) / COMPARE / comparison / "run.json")["settings"]
    first = settings.get("first_seed", 0)
    held = {folder: read_csv(Path(root) / HELD_OUT / folder / "episodes.csv") for folder, _, _ in GYM_STUDENTS}
    seeds = [int(row["seed"]) for row in held[GYM_STUDENTS[0][0]]]
    return markdown_table([
        ("agent", lambda s: f"`{s[0]}`"),
        (f"gym-pusht episodes {first}-{first + settings['tasks'] - 1}",
         lambda s: episodes_interval(episode_successes(root, comparison, s[1])[s[2]])),
        (f"episodes {min(seeds)}-{max(seeds)}",
         lambda s: episodes_interval(r["success"] == "True" for r in held[s[0]])),
    ], GYM_STUDENTS)


def levers_table(root=".") -> str:
    """docs/gym_pusht.md's table of the planner's model levers (docs/gym_pusht/levers.csv)."""
    rows = read_csv(Path(root) / "docs/gym_pusht/levers.csv")
    return markdown_table([
        ("model the planner plans on, cost", itemgetter("model")),
        field(f"success ({rows[0]['episodes']} episodes)", "success", ".2f"),
        field("avg max reward", "max_reward", ".3f"), field("final coverage", "final_coverage", ".3f"),
        field("planning s per episode", "planning_s_per_episode", ".1f"),
    ], rows, rule=["---"] + ["---:"] * 4)


def gym_rho_table(root=".") -> str:
    """docs/gym_pusht.md's table of success against the rho planned or trained at, per method and
    world (docs/gym_pusht/rho.csv)."""
    rows = read_csv(Path(root) / "docs/gym_pusht/rho.csv")
    table = pivot(rows, lambda r: float(r["rho"]), itemgetter("method", "world"))
    methods = list(dict.fromkeys(method for cells in table.values() for method, _ in cells))
    keys = sorted({key for cells in table.values() for key in cells}, key=lambda k: (methods.index(k[0]), k[1]))
    columns = [("rho planned at / trained down to", lambda rho: exponent(rho))]
    columns += [(f"{method} in {'LogPush' if world == 'logpush' else world}",
                 lambda rho, key=(method, world): number(table[rho].get(key, {}).get("success_rate"), ".2f"))
                for method, world in keys]
    return markdown_table(columns, sorted(table, reverse=True), rule=["---"] + ["---:"] * len(keys))


# -- stored models (docs/imitation.md, docs/diffusion.md) --------------------------------------------

def stored_model(root, name: str) -> dict:
    """A stored model's run.json with its ``name``, its test evaluation (``eval``: its
    eval_<preset>_test.json, or {}) and that evaluation's preset (``eval_preset``)."""
    folder = Path(root) / MODELS / name
    found = sorted(folder.glob("eval_*_test.json"))
    return {**read_json(folder / "run.json"), "name": name, "eval": read_json(found[0]) if found else {},
            "eval_preset": found[0].name[len("eval_"):-len("_test.json")] if found else None}


def tested(model: dict) -> str:
    """A model's test success with its interval (its eval file), its tasks and the rho it was executed at."""
    found = model["eval"]
    if not found:
        return "-"
    return (f"{interval(found['success_rate'], found['success_rate_ci95'])} "
            f"({found['n_tasks']} tasks, rho {exponent(found['rho'])})")


def teacher_cell(run: dict) -> str:
    """A student's teacher: a stored agent and its iterate, or the planner and its cost weights."""
    if run.get("teacher_iterate") == "planner":
        weights = ", ".join(f"{k} {v:g}" for k, v in (run.get("planner_options") or {}).items())
        return f"`{run['teacher']}` MPC" + (f" ({weights})" if weights else "")
    return f"`{run['teacher']}`, " + ("chosen" if run.get("teacher_iterate") == "best" else "last iterate")


def lever(settings: dict) -> str:
    """A student's lever of robustness from its settings: randomised parameters, action and observation noise."""
    levers = [f"randomised {', '.join(settings['randomise'])}"] if settings.get("randomise") else []
    levers += [f"{kind} noise {settings[f'{kind}_noise']:g}" for kind in ("action", "obs")
               if settings.get(f"{kind}_noise")]
    return ", ".join(levers) or "-"


MODEL = ("model", lambda m: f"`models/{m['name']}`")
TESTED = ("test success [95% CI] (`logpush evaluate`)", tested)
SCORE = ("DP score", lambda m: number(m["eval"].get("dp_score"), ".2f"))
STUDENT_COLUMNS = {
    "student": ("student", lambda m: f"`{m['name']}`"),
    "teacher": ("teacher", teacher_cell),
    "observation": ("observation", itemgetter("obs_type")),
    "lever": ("lever", lambda m: lever(m["settings"])),
    "samples": field("labelled states", "samples", ",.0f"),
    "training": field("training wall s", "wall_time_s", ",.0f"),
    "test": ("LogPush test success [95% CI]",
             lambda m: f"{interval(m['test_success'], m['test_success_ci95'])} "
                       f"({m['settings']['eval_tasks']} tasks of `{m['preset']}`, rho {exponent(m['rho'])})"),
    "acting": ("acting, batch of 100", lambda m: f"{short(m['act_us_per_step'] / 1e3)} ms"),
}


def student_table(root, names, columns) -> str:
    """docs/imitation.md's table of the DAgger students ``names``, with the STUDENT_COLUMNS ``columns`` (run.json)."""
    return markdown_table([STUDENT_COLUMNS[c] for c in columns], [stored_model(root, n) for n in names])


def dagger_table(root=".", name="dagger_pusht") -> str:
    """docs/imitation.md's table of a DAgger run's rounds (run.json's ``dagger.history``; round 0:
    the BC model it started from)."""
    run = read_json(Path(root) / MODELS / name / "run.json")["dagger"]
    base = read_json(Path(root) / run["base_model"] / "run.json")
    rounds = [{"training_time_s": base["wall_time_s"], "final_loss": base["final_loss"], **run["history"][0]}]
    rounds += run["history"][1:]
    return markdown_table([
        ("round", lambda h: f"{h['round']}" + (" (BC)" if h["round"] == 0 else "")),
        field("new states (labelled)", "new_samples", ",.0f"), field("aggregate", "samples", ",.0f"),
        field("rollout success", "rollout_success", ".2f"), field("labelling s", "labelling_planning_time_s", ",.0f"),
        field("training s", "training_time_s", ",.0f"),
        (f"test success ({run['eval_tasks']} tasks)", lambda h: interval(h["test_success"], h["test_success_ci95"])),
        ("test final position error", lambda h: f"{1e3 * h['test_final_pos_error_mean_m']:.0f} mm"),
        ("training loss", lambda h: exponent(h["final_loss"])),
    ], rounds)


def bc_pixels_table(root=".", names=("bc_box_pixels",)) -> str:
    """docs/imitation.md's row of the stored pixel BC model (run.json, its eval file)."""
    return markdown_table([
        MODEL, ("epochs", lambda m: str(m["settings"]["epochs"])),
        ("batch", lambda m: str(m["settings"]["batch_size"])),
        field("training s", "wall_time_s", ",.0f"), ("training loss", lambda m: exponent(m["final_loss"])), TESTED,
        ("test final position error", lambda m: f"{1e3 * m['eval']['final_pos_error_mean_m']:.0f} mm"),
    ], [stored_model(root, n) for n in names])


DIFFUSION_MODELS = ("diffusion_box", "diffusion_pusht_norot", "diffusion_pusht", "diffusion_pusht_pixels")
TEACHER_DATA_MODELS = ("diffusion_pusht", "diffusion_pusht_teacher", "diffusion_pusht_pixels",
                       "diffusion_pusht_teacher_pixels")


def diffusion_table(root=".", names=DIFFUSION_MODELS) -> str:
    """docs/diffusion.md's stored models: epochs and training time (run.json), test success and
    score (eval file), and BC on the state of the same preset (models/bc_<preset>'s eval file)."""
    def bc(model):
        bc_model = stored_model(root, f"bc_{model['eval_preset']}")
        return f"{bc_model['eval']['success_rate']:.2f} (`models/{bc_model['name']}`)"

    return markdown_table([
        MODEL, ("observation", itemgetter("obs_type")),
        ("epochs (training)", lambda m: f"{m['settings']['epochs']} ({m['wall_time_s'] / 60:.0f} min)"),
        TESTED, SCORE, ("BC on the state (same tasks and rho)", bc)], [stored_model(root, n) for n in names])


def teacher_data_table(root=".", names=TEACHER_DATA_MODELS, comparison="pusht") -> str:
    """docs/imitation.md's Diffusion Policy models on planner and teacher data: data, gradient
    steps, training (run.json), success in the stored comparison (its summary row names the model)
    and by ``logpush evaluate`` (eval file)."""
    rows = {row["note"].split(";")[0].removeprefix("stored model "): row
            for row in read_csv(Path(root) / COMPARE / comparison / "summary.csv")}
    settings = read_json(Path(root) / COMPARE / comparison / "run.json")["settings"]
    return markdown_table([
        MODEL, ("data", lambda m: f"{m['episodes']:,} episodes of `{m['dataset']}` ({m['samples']:,} samples, "
                                  f"rho {exponent(m['rho'])}), {m['obs_type']}"),
        ("gradient steps", lambda m: f"{m['gradient_steps']:,} ({m['settings']['epochs']} epochs)"),
        ("training s", lambda m: f"{m['wall_time_s']:,.0f}"),
        (f"success in docs/compare/{comparison} ({settings['tasks']} test tasks, rho {exponent(settings['rhos'][0])})",
         lambda m: rows[m["name"]]["success_ci"] if m["name"] in rows else "-"),
        TESTED, SCORE], [stored_model(root, n) for n in names])


def scaling_table(root=".") -> str:
    """docs/diffusion.md's data scaling table (docs/imitation_scaling.csv): per number of
    demonstrations each learner's success with its interval, score and training time."""
    table = pivot(read_csv(Path(root) / "docs/imitation_scaling.csv"), lambda r: int(r["episodes"]), itemgetter("algo"))
    algos = list(dict.fromkeys(algo for cells in table.values() for algo in cells))
    columns = [("demonstrations (planning s)",
                lambda n: f"{n} ({float(next(iter(table[n].values()))['planning_s']):.0f})")]
    for algo in algos:
        def get(n, key, algo=algo):
            return table[n].get(algo, {}).get(key)

        columns += [(f"{algo} success, 100 test tasks at rho 1e-6 [95% CI]",
                     lambda n, get=get: "-" if get(n, "success_rate") is None
                     else interval(get(n, "success_rate"), (get(n, "ci_low"), get(n, "ci_high")))),
                    (f"{algo} score", lambda n, get=get: number(get(n, "dp_score"), ".2f")),
                    (f"{algo} training s", lambda n, get=get: number(get(n, "training_s"), ",.0f"))]
    return markdown_table(columns, sorted(table))


def planner_demos_table(root=".") -> str:
    """docs/data_engine.md's table of Diffusion Policy trained on LogPush-made demonstrations
    (``models/diffusion_pusht_mpc_*``, ``_shac_*``) and evaluated in plain gym-pusht (``demo_scaling``)."""
    return demo_table(scaling_rows(planner_demo_models(root)))


def acting_study_table(root=".") -> str:
    """docs/data_engine.md's table of the stored Diffusion Policies under other acting settings
    (``demo_scaling.acting_rows``: the models with an ``acting/`` folder)."""
    return acting_table(acting_rows(d for d in planner_demo_models(root) if (d / ACTING_DIR).is_dir()))


def planner_demos_figure(root, path) -> Path:
    """The figure of ``planner_demos_table``'s rows (``demo_scaling.scaling_figure``)."""
    return scaling_figure(scaling_rows(planner_demo_models(root)), path)


def teacher_study_table(root=".") -> str:
    """docs/imitation.md's table of the teacher variants' students (``teaching.teacher_study``)."""
    return study_table(study_rows(root))


def teacher_study_figure(root, path) -> Path:
    """The figure of ``teacher_study_table``'s rows."""
    return study_figure(study_rows(root), path)


TEACHER_LABELS = "docs/imitation_teacher/labels.csv"  # benchmarks/teacher_labels.py --csv


def teacher_labels_table(root=".") -> str:
    """docs/imitation.md's table of how learnable each teacher's labels are (``teaching.label_study``)."""
    path = Path(root) / TEACHER_LABELS
    rows = read_csv(path) if path.is_file() else []
    return markdown_table([("teacher", itemgetter("what")), field("states", "states", ",.0f"),
                           field("label change per 1 mm, median", "sensitivity_median", ".4f"),
                           field("mean", "sensitivity_mean", ".3f"), field("student's fit: train", "fit_train", ".4f"),
                           field("held out", "fit_held_out", ".3f"), field("saturated", "saturated", ".2f"),
                           field("wall s", "wall_s", ",.0f")],
                          rows, ["---", "---:", "---:", "---:", "---:", "---:", "---:", "---:"])


def augment_study_table(root=".") -> str:
    """docs/imitation.md's table of the pixel students of one budget under each frame augmentation,
    judged on gym-pusht's selection episodes (``teaching.teacher_study.AUGMENT_VARIANTS``)."""
    return study_table(study_rows(root, AUGMENT_VARIANTS, SELECT_DIR), first="frame augmentation")


def augment_study_figure(root, path) -> Path:
    """The figure of ``augment_study_table``'s rows."""
    return study_figure(study_rows(root, AUGMENT_VARIANTS, SELECT_DIR), path,
                        title="One pixel student, one label budget, {n} frame augmentations")


def planner_demo_models(root) -> list:
    """The stored Diffusion Policies trained on LogPush-made demonstrations and evaluated in gym-pusht."""
    return sorted(p for prefix in DEMO_SOURCES for p in (Path(root) / MODELS).glob(prefix + "*")
                  if (p / EVAL_DIR / "summary.json").is_file())


def data_engine_table(root=".") -> str:
    """docs/data_engine.md's table of ``benchmarks/data_engine.py`` (docs/data_engine/data_engine.csv):
    each source's and export's episodes, success, wall time, rate and disk use, and the replay errors."""
    return markdown_table([
        ("step", itemgetter("step")), ("episodes", itemgetter("episodes")),
        ("success", lambda r: number(r["success_rate"], ".3f")), ("steps", lambda r: number(r["steps"], ",.0f")),
        ("wall s", lambda r: number(r["wall_s"], ",.0f")), ("episodes / s", lambda r: number(r["episodes_per_s"], ".3g")),
        ("disk MB", lambda r: number(r["disk_mb"], ",.0f")), ("raw MB", lambda r: number(r["raw_mb"], ",.0f")),
        ("replay error px: median", lambda r: number(r["replay_median_px"], ".2g")),
        ("max", lambda r: number(r["replay_max_px"], ".2g")),
    ], read_csv(Path(root) / "docs/data_engine/data_engine.csv"))


def frame_style_table(root=".") -> str:
    """docs/imitation.md's table of ``benchmarks/gym_style_frames.py`` (docs/gym_pusht/frame_style.csv,
    one row per frame): LogPush's gym-pusht-style frames against gym-pusht's own."""
    frames = read_csv(Path(root) / "docs/gym_pusht/frame_style.csv")
    differing = [int(r["pixels_differing"]) for r in frames]
    marks = sum(int(r["pixels_towards_collision_marks"]) for r in frames)
    row = {"frames": f"{len(frames)} ({sum(int(r['contact']) for r in frames)})",
           "equal": f"{sum(d == 0 for d in differing) / len(frames):.1%}",
           "per frame": f"{sum(differing) / len(frames):.2f} ({max(differing)})", "marks": str(marks),
           "other": str(sum(differing) - marks)}
    return markdown_table([("frames (with contact)", itemgetter("frames")), ("equal pixel for pixel", itemgetter("equal")),
                           ("differing pixels per frame, mean (max)", itemgetter("per frame")),
                           ("of them towards the collision marks", itemgetter("marks")),
                           ("other differing pixels", itemgetter("other"))], [row])


def pose_reading_table(root=".") -> str:
    """docs/gym_pusht.md's table of ``benchmarks/pose_reading.py`` (docs/gym_pusht/pose_reading.csv):
    each reader's errors on LogPush's drawn frames and on gym-pusht's own."""
    def spread(name):
        return lambda r: f"{float(r[name + '_mean']):.2f} / {float(r[name + '_p95']):.2f} / {float(r[name + '_max']):.2f}"

    return markdown_table([("reader", itemgetter("reader")), ("frames", itemgetter("frames")), ("n", itemgetter("n")),
                           ("block position, px: mean / p95 / max", spread("block_px")),
                           ("block angle, deg: mean / p95 / max", spread("angle_deg")),
                           ("pusher position, px: mean / p95 / max", spread("pusher_px")),
                           ("success of its episodes", lambda r: r["success"] or "-")],
                          read_csv(Path(root) / "docs/gym_pusht/pose_reading.csv"))


# -- other stored measurements (docs/first_order.md, docs/calibration.md) ----------------------------

def gradients_table(root=".", actors=("box", "pusht")) -> str:
    """docs/first_order.md's gradient study (docs/policy_gradients/<actor>.csv): per actor and
    window the finite-difference cosine at every rho, the first-order variance and largest sample
    norm at the largest and smallest rho, the zeroth-order variance at the largest."""
    folder = Path(root) / "docs/policy_gradients"
    rows = [(read_json(folder / f"{actor}.json")["model"], window, cells) for actor in actors
            for window, cells in pivot(read_csv(folder / f"{actor}.csv"), itemgetter("window"),
                                       itemgetter("rho")).items()]
    rhos = list(rows[0][2])
    ends = [rhos[0], rhos[-1]]

    def at(key, chosen, fmt=short):
        return lambda r: " / ".join(fmt(r[2][rho][key]) for rho in chosen)

    def label(chosen):
        return " / ".join(exponent(rho) for rho in chosen)

    return markdown_table([
        (f"actor ({rows[0][2][rhos[0]]['samples']} start states)", lambda r: f"`{r[0]}`"), ("window", itemgetter(1)),
        (f"fd_cosine at rho {label(rhos)}", at("fd_cosine", rhos, lambda v: number(v, ".2f"))),
        (f"first-order variance at {label(ends)}", at("fo_var", ends)),
        (f"largest first-order sample norm at {label(ends)}", at("fo_sample_norm_max", ends)),
        (f"zeroth-order variance at {label(rhos[:1])}", at("zo_var", rhos[:1])),
    ], rows)


def bootstrap_table(root=".") -> str:
    """docs/calibration.md's table of the fit's spread, from docs/calibration/bootstrap.json
    (``logpush calibrate --bootstrap``): per parameter the preset's value, the resamples' min and
    max and their 5th and 95th percentiles."""
    spread = read_json(Path(root) / "docs/calibration/bootstrap.json")["spread"]
    return markdown_table([
        ("parameter", itemgetter(0)), ("preset", lambda p: f"{p[1]['preset']:.4g}"),
        ("min", lambda p: f"{p[1]['min']:.4g}"), ("max", lambda p: f"{p[1]['max']:.4g}"),
        ("5th - 95th percentile", lambda p: f"{p[1]['p5']:.4g} - {p[1]['p95']:.4g}"),
    ], spread.items(), rule=["---", "---:", "---:", "---:", "---"])


HARD_PLANNERS = Path("docs/hard/planners.csv")  # benchmarks/hard_suite.py --csv
HARD_LEARNERS = (("compiled PPO (rejax), one policy per kind", "hard_{kind}_ppo_rejax", "ppo compiled"),
                 ("SHAC, one policy per kind", "hard_{kind}_shac", "shac"))
# (method, models/ folder of each kind, its compare name): rows where every kind has the seed
HARD_KINDS = ("obstacle", "wall", "slot")
HARD_PLANNER_NAMES = {"ilqr": "iLQR MPC", "mppi": "MPPI", "ipopt": "planner MPC", "global": "global planner"}  # compare's names
HARD_TITLE = "hard suite: the first `hard/test` tasks the planners ran (learners: one policy per kind, seeds pooled)"


def hard_suite_table(root=".") -> str:
    """docs/environment_contact.md's table of every method on ``hard/test``: per kind the tasks
    solved of those the planners ran (HARD_PLANNERS), the learners on the same tasks (their stored
    evaluations of each kind's test split, one row per seed) and on the whole split."""
    runs, seeds = hard_planner_runs(root)
    rows = []
    for name, mine in runs.items():
        times = [float(r["plan_time_s"]) for r in mine]
        rows.append({"method": HARD_PLANNER_NAMES[name],
                     **{k: [r["success"] == "True" for r in mine if r["kind"] == k] for k in HARD_KINDS},
                     "time": f"{statistics.median(times):.1f} / {max(times):.1f}", "whole": "-"})
    for method, pattern, _ in HARD_LEARNERS:
        for seed in hard_seeds(root, pattern):
            episodes = hard_episodes(root, pattern, seed)
            whole = [r["success"] == "True" for k in HARD_KINDS for r in episodes[k]]
            rows.append({"method": f"{method}, {seed.replace('_', ' ')}",
                         **{k: [r["success"] == "True" for r in episodes[k] if int(r["seed"]) in seeds] for k in HARD_KINDS},
                         "time": "-", "whole": f"{sum(whole)} of {len(whole)}"})

    def share(solved):
        return f"{sum(solved)} of {len(solved)}" if solved else "-"

    return markdown_table([("method", itemgetter("method"))] + [(k, lambda r, k=k: share(r[k])) for k in HARD_KINDS] + [
        ("all", lambda r: share([x for k in HARD_KINDS for x in r[k]])),
        ("planning s per task: median / max", itemgetter("time")), ("whole test split (100 tasks)", itemgetter("whole")),
    ], rows)


HARD_SEED_SWEEPS = tuple((f"{learner}, {kind}", f"hard_{kind}_{sweep}") for kind in ("wall", "obstacle", "slot")
                         for learner, sweep in (("SHAC", "shac"), ("compiled PPO (rejax)", "ppo_rejax")))


def hard_seeds_table(root=".") -> str:
    """docs/rl.md's table of the learners' seeds per hard kind (the stored sweeps of HARD_SEED_SWEEPS,
    their summary.json: ``logpush evaluate`` of each sweep on ``hard_<kind>/test``): per seed the
    tasks solved and the mean final coverage, the success IQM and the training wall time per seed."""
    sweeps = [(learner, stored_sweep(root, name)) for learner, name in HARD_SEED_SWEEPS
              if (Path(root) / MODELS / name / "summary.json").is_file()]
    return markdown_table([
        ("learner, kind", itemgetter(0)), ("seeds", lambda r: ", ".join(map(str, r[1]["seeds"]))),
        ("env steps per seed", lambda r: ", ".join(dict.fromkeys(f"{x['env_steps']:,}" for x in r[1]["runs"]))),
        ("test tasks solved per seed", lambda r: ", ".join(f"{round(x['success_rate'] * x['n_tasks'])} of {x['n_tasks']}"
                                                           for x in r[1]["per_seed"])),
        ("final coverage, mean, per seed", lambda r: ", ".join(f"{x['final_coverage_mean']:.2f}" for x in r[1]["per_seed"])),
        ("success IQM [95% CI]", lambda r: IQM[1](r[1])),
        ("training s per seed: mean (min-max)", lambda r: walls(r[1])),
    ], sweeps)


def hard_curves_figure(root, path, kind: str) -> Path:
    """The validation coverage curves of ``kind``'s stored HARD_SEED_SWEEPS (``curves.plot_learning_curves``)."""
    from ..evaluation.curves import plot_learning_curves

    return plot_learning_curves([Path(root) / MODELS / name for _, name in HARD_SEED_SWEEPS
                                 if name.startswith(f"hard_{kind}_") and (Path(root) / MODELS / name).is_dir()],
                                path, key="final_coverage_mean")


def hard_planner_runs(root) -> tuple:
    """(planner -> its rows of HARD_PLANNERS, in the file's order; the task seeds they ran)."""
    runs = {}
    for r in read_csv(Path(root) / HARD_PLANNERS):
        runs.setdefault(r["planner"], []).append(r)
    return runs, {int(r["seed"]) for rows in runs.values() for r in rows}


def hard_seeds(root, pattern: str) -> list:
    """The seed folders (``seed_<k>``) that every kind's stored learner of ``pattern`` has."""
    folders = [{p.name for p in (Path(root) / MODELS / pattern.format(kind=k)).glob("seed_*")} for k in HARD_KINDS]
    return sorted(set.intersection(*folders))


def hard_episodes(root, pattern: str, seed: str) -> dict:
    """kind -> the rows of the stored learner's evaluation on that kind's test split."""
    return {k: read_csv(Path(root) / MODELS / pattern.format(kind=k) / seed / f"eval_hard_{k}_test.csv")
            for k in HARD_KINDS}


def hard_summary(root=".") -> dict:
    """The headline table's hard-suite column: compare name -> a summary row (``success_ci``: the
    mean success on the planners' tasks with a bootstrap interval over episodes; a planner's
    median planning s per task; a learner's seeds as ``runs``)."""
    from ..evaluation.statistics import format_interval, interval_estimates

    runs, seeds = hard_planner_runs(root)

    def row(successes, **extra):
        est = interval_estimates({"m": [[float(x)] for x in successes]})["m"]
        return {"success_ci": format_interval(est["mean"], est["mean_ci"]), **extra}

    table = {}
    for name, mine in runs.items():
        table[HARD_PLANNER_NAMES[name]] = row([r["success"] == "True" for r in mine],
                                              planning_s_per_task=statistics.median(float(r["plan_time_s"]) for r in mine))
    for _, pattern, method in HARD_LEARNERS:
        runs = hard_seeds(root, pattern)
        if not runs:
            continue
        table[method] = row([r["success"] == "True" for seed in runs for rows in hard_episodes(root, pattern, seed).values()
                             for r in rows if int(r["seed"]) in seeds], runs=len(runs))
    return table
