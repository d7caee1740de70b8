"""The files of a training run directory and of a sweep (``DIR/seed_<k>/`` runs), shared by
every learner: ``run.json`` (settings and summary), ``evaluations.csv`` (the learning curve
on the validation suite, columns ``EVAL_KEYS``), ``sweep.json``."""
from __future__ import annotations

import json
from pathlib import Path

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


def saved_algo(model_dir) -> str | None:
    """The ``algo`` in ``model_dir/run.json``, or None where there is no run.json."""
    path = Path(model_dir) / RUN_FILE
    return json.loads(path.read_text()).get("algo") if path.is_file() else None
