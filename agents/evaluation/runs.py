"""The files of a training run directory and of a sweep (``DIR/seed_<k>/`` runs), shared by
every learner: ``run.json`` (settings and summary), ``evaluations.csv`` (the learning curve
on the validation suite, columns ``EVAL_KEYS``), ``sweep.json``."""
from __future__ import annotations

import json
from pathlib import Path

from .stored_files import read_json

RUN_FILE = "run.json"
SWEEP_FILE = "sweep.json"
SEED_PREFIX = "seed_"
EVAL_FILE = "evaluations.csv"
EVAL_KEYS = ("timesteps", "wall_time_s", "train_rho", "success_rate", "final_coverage_mean",
             "final_pos_error_mean_m", "final_angle_error_mean_rad", "steps_to_success_mean", "return_mean")


def seed_dirs(path) -> list[Path]:
    """The run directories ``path/seed_<k>/`` (those with a run.json), by seed; [] when
    ``path`` is not a sweep."""
    found = []
    for child in Path(path).glob(f"{SEED_PREFIX}*"):
        suffix = child.name[len(SEED_PREFIX):]
        if suffix.isdigit() and (child / RUN_FILE).is_file():
            found.append((int(suffix), child))
    return [child for _, child in sorted(found)]


def stored_path(path) -> str:
    """How a result file names an input path: its folder and file name only
    (``pusht200/demos.zarr``), never a path of the machine that made it."""
    return "/".join(Path(path).resolve().parts[-2:])


def read_run(model_dir) -> dict:
    """``model_dir``'s run.json; a ValueError names a directory without one (not a `logpush
    train` output) or a run.json that is not JSON."""
    path = Path(model_dir) / RUN_FILE
    if not path.is_file():
        raise ValueError(f"no {RUN_FILE} in model directory {str(model_dir)!r}: not a `logpush train` output")
    return read_json(path)


def saved_algo(model_dir) -> str | None:
    """The ``algo`` in ``model_dir/run.json``, or None where there is no run.json."""
    path = Path(model_dir) / RUN_FILE
    return read_json(path).get("algo") if path.is_file() else None


BEST_DIR = "best"
CHOICE_FILE = "choice.json"
ITERATES = ("chosen", "last")  # the actor a stored run acts with: the one chosen on validation, or the last


def choose(history) -> int:
    """The index of the evaluation whose actor a run keeps in ``best/``: the first with the
    largest (success rate, mean final coverage) on the validation suite (dicts with those keys)."""
    scores = [(float(h["success_rate"]), float(h["final_coverage_mean"])) for h in history]
    if not scores:
        raise ValueError("no evaluations to choose from")
    return max(range(len(scores)), key=lambda i: (scores[i], -i))


def write_choice(run_dir, history, suite: str, success_threshold: float = 0.95,  # 0.95: the env's default
                 rho: float | None = None, substeps: int = 1) -> dict:
    """``run_dir/best/choice.json``: the rule, the validation suite it read (its episodes
    succeeding at coverage ``success_threshold``, at ``rho`` (N m; None: the run's) with
    ``substeps``), the chosen evaluation and the whole validation curve (timesteps, success
    rate, mean final coverage)."""
    if not suite.endswith("/validation"):
        raise ValueError(f"the iterate is chosen on a validation suite, got {suite!r}")
    index = choose(history)
    def point(h) -> dict:
        return {"timesteps": int(h["timesteps"]), "success_rate": float(h["success_rate"]),
                "final_coverage_mean": float(h["final_coverage_mean"])}

    choice = {"rule": "first evaluation with the largest (success_rate, final_coverage_mean)", "suite": suite,
              "success_threshold": float(success_threshold), "rho": rho, "substeps": int(substeps), "index": index, "chosen": point(history[index]),
              "curve": [point(h) for h in history]}
    path = Path(run_dir) / BEST_DIR / CHOICE_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(choice, indent=2))
    return choice


def chosen_dir(model_dir, iterate: str = "chosen") -> Path:
    """The folder of the actor that ``model_dir``'s run acts with: ``best/`` (chosen on the
    validation suite) where the run keeps one and ``iterate`` is ``chosen``, else the run's own."""
    if iterate not in ITERATES:
        raise ValueError(f"unknown iterate {iterate!r}; choose one of {list(ITERATES)}")
    best = Path(model_dir) / BEST_DIR
    return best if iterate == "chosen" and (best / RUN_FILE).is_file() else Path(model_dir)


def add_iterate_option(parser, what: str) -> None:
    """``--last-iterate``: ``what`` acts with its run's last actor instead of the ``best/`` one
    chosen on the validation suite (sets ``iterate``)."""
    parser.add_argument("--last-iterate", dest="iterate", action="store_const", const="last", default="chosen",
                        help=f"{what} acts with its run's last actor, not the best/ one chosen on the validation "
                             "suite (where the run keeps one)")
