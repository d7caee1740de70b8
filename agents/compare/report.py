"""``logpush report``: every results table of the pages that quote stored result files, made from those files.

Each of ``BLOCKS`` is (page, name, make): the table ``make(root)`` (``doc_tables.py``) stands in
the page between the lines ``markers(name)``.  ``logpush report`` rewrites every block (and redraws ``FIGURES``);
``logpush report --check`` fails (exit 2, one line naming the page) when a committed block
differs from the files, as the test suite does.  Tables of numbers that no file stores stay
hand-typed in the pages, marked "measured by hand, not stored".
"""
from __future__ import annotations

from functools import partial
from pathlib import Path

from . import doc_tables as tables
from .race import race_figure, race_markdown

BLOCKS = (
    ("README.md", "headline", partial(tables.headline_table, only=tables.README_METHODS, names=tables.README_SOURCES)),
    ("docs/results.md", "every method", tables.headline_table),
    ("models/README.md", "sweep", tables.sweep_table),
    ("docs/calibration.md", "bootstrap", tables.bootstrap_table),
    ("docs/compare.md", "box comparison", partial(tables.comparison_table, name="box")),
    ("docs/compare.md", "pusht_norot comparison", partial(tables.comparison_table, name="pusht_norot")),
    ("docs/compare.md", "pusht comparison", partial(tables.comparison_table, name="pusht")),
    ("docs/gym_pusht.md", "gym-pusht comparison", partial(tables.gym_table, name="gym_pusht")),
    ("docs/gym_pusht.md", "levers", tables.levers_table),
    ("docs/gym_pusht.md", "gym-pusht rho", tables.gym_rho_table),
    ("docs/gym_pusht.md", "calibrated comparison",
     partial(tables.gym_table, name="gym_pusht_calibrated", against="gym_pusht")),
    ("docs/gym_pusht.md", "calibrated SHAC sweeps", tables.gym_sweep_table),
    ("docs/gym_pusht.md", "near-hard check", tables.near_hard_table),
    ("docs/gym_pusht.md", "pose reading", tables.pose_reading_table),
    ("docs/first_order.md", "SHAC sweeps", partial(tables.sweep_table, names=tables.SHAC_SWEEPS)),
    ("docs/first_order.md", "SHAC validation", partial(tables.validation_table, name="pusht_shac")),
    ("docs/first_order.md", "policy gradients", tables.gradients_table),
    ("docs/imitation.md", "DAgger rounds", tables.dagger_table),
    ("docs/imitation.md", "DAgger comparison", partial(tables.comparison_table, name="pusht", only=("bc", "dagger"))),
    ("docs/imitation.md", "pixel BC", tables.bc_pixels_table),
    ("docs/imitation.md", "students", partial(
        tables.student_table, names=("student_pusht_state", "student_pusht_pixels", "student_pusht_gym_state",
                                     "student_pusht_gymstyle_pixels"),
        columns=("student", "teacher", "observation", "samples", "training", "test", "acting"))),
    ("docs/imitation.md", "held-out students", tables.held_out_table),
    ("docs/imitation.md", "chosen-teacher students", partial(
        tables.student_table, names=("student_pusht_gym_state", "student_pusht_gym_shacbest_state",
                                     "student_pusht_gym_shacbest_random_state",
                                     "student_pusht_gym_shacbest_noise_state",
                                     "student_pusht_gym_shacselected_random_state",
                                     "student_pusht_gym_shacchosen_random_state",
                                     "student_pusht_gym_shacbest_gym_pixels",
                                     "student_pusht_gym_shacchosen_random_gym_pixels",
                                     "student_pusht_gym_ilqr_state"),
        columns=("student", "teacher", "lever", "samples", "training", "test"))),
    ("docs/imitation.md", "gym-pusht frames", tables.frame_style_table),
    ("docs/imitation.md", "teacher imitation", tables.teacher_table),
    ("docs/imitation.md", "teacher data", tables.teacher_data_table),
    ("docs/imitation.md", "teacher variants", tables.teacher_study_table),
    ("docs/imitation.md", "teacher labels", tables.teacher_labels_table),
    ("docs/imitation.md", "pixel augmentation", tables.augment_study_table),
    ("docs/rl.md", "10M seeds", partial(tables.seeds_table, name="pusht_ppo_none_10M")),
    ("docs/rl.md", "compiled sweeps", partial(tables.sweep_table, names=tables.COMPILED_SWEEPS)),
    ("docs/rl.md", "compiled smoothing", partial(tables.sweep_table, names=tables.SMOOTHING_SWEEPS)),
    ("docs/rl.md", "race pusht", partial(race_markdown, preset="pusht")),
    ("docs/rl.md", "race pusht_gym", partial(race_markdown, preset="pusht_gym")),
    ("docs/diffusion.md", "stored diffusion models", tables.diffusion_table),
    ("docs/diffusion.md", "data scaling", tables.scaling_table),
    ("docs/data_engine.md", "planner demonstrations", tables.planner_demos_table),
    ("docs/data_engine.md", "acting settings", tables.acting_study_table),
    ("docs/environment_contact.md", "hard suite", tables.hard_suite_table),
    ("docs/rl.md", "hard seeds", tables.hard_seeds_table),
    ("docs/data_engine.md", "data engine benchmark", tables.data_engine_table),
)
FIGURES = (("docs/data_engine/dp_scaling.png", tables.planner_demos_figure),
           ("docs/imitation_teacher/teacher_variants.png", tables.teacher_study_figure),
           ("docs/imitation_teacher/pixel_augmentation.png", tables.augment_study_figure),
           ("docs/race/pusht.png", partial(race_figure, preset="pusht")),
           ("docs/race/pusht_gym.png", partial(race_figure, preset="pusht_gym")),
           ("docs/gym_pusht/near_hard.png", tables.near_hard_figure),
           *((f"docs/hard/{kind}_learning_curves.png", partial(tables.hard_curves_figure, kind=kind))
             for kind in tables.HARD_KINDS))  # (path, draw(root, path)): redrawn


def markers(name: str) -> tuple:
    """The lines that open and close the generated block ``name`` in a page."""
    return f"<!-- {name} table: made by `logpush report` -->", f"<!-- end of {name} table -->"


def replace_block(text: str, table: str, begin: str, end: str) -> str:
    """``text`` with the block between ``begin`` and ``end`` replaced by ``table``."""
    if begin not in text or end not in text:
        raise ValueError(f"no generated block (the lines {begin!r} and {end!r})")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{table}{end}{tail}"


def report(root=".", check: bool = False, pages=None) -> dict:
    """Rewrite (with ``check``: only compare) every block of ``BLOCKS`` in the pages under
    ``pages`` (default: ``root``), each made from the stored files under ``root``; nothing is
    written unless every block could be made."""
    root = Path(root)
    pages = root if pages is None else Path(pages)
    texts, stale = {}, {}
    for page, name, make in BLOCKS:
        path = pages / page
        text = texts.setdefault(path, path.read_text())
        try:
            texts[path] = replace_block(text, make(root), *markers(name))
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None
        if texts[path] != text:
            stale.setdefault(path, []).append(name)
    if check and stale:
        path, names = next(iter(stale.items()))
        raise ValueError(f"{path}: the generated {', '.join(names)} table(s) differ from the stored files under "
                         f"{str(root)!r}: run `logpush report`")
    if check:
        return {"up_to_date": True, "blocks": len(BLOCKS)}
    for path in stale:
        path.write_text(texts[path])
    for path, draw in FIGURES:
        draw(root, pages / path)
    return {"rewritten": {str(path): names for path, names in stale.items()}, "blocks": len(BLOCKS)}


def _run(args) -> dict:
    return report(args.root, args.check, args.pages)


def add_subcommands(subparsers) -> None:
    """Add ``report`` to an argparse subparsers object."""
    cmd = subparsers.add_parser("report", help="the results tables of the README, docs/ and models/README.md, from "
                                               "the stored files")
    cmd.add_argument("--root", default=".", help="the repository folder whose stored files the tables are made from")
    cmd.add_argument("--pages", default=None, help="the folder of the pages (README.md, docs/*.md, models/README.md) "
                                                   "to rewrite or check (default: --root)")
    cmd.add_argument("--check", action="store_true", help="only check that every generated table matches the files")
    cmd.set_defaults(func=_run)
