"""Every model folder stored in ``models/`` (a sweep: its first run; Diffusion Policy on its
own push-T layout included) still loads through ``agents.models.load_agent`` (the class paths
its files record included) and acts one step in LogPush (a hard-suite run: in a task of its
kind); where its test-suite CSV is stored, it replays the first task of that CSV to the same
outcome.  Every run's files, each seed's too, are read whole by ``test_registry``."""
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.evaluate import hard_batch, run_suite
from agents.evaluation.runs import RUN_FILE, SEED_PREFIX
from agents.evaluation.suites import get_suite, preset_of
from agents.models import load_agent
from logpush_env.hard_tasks import make_task
from logpush_env.registration import HARD_ID
from logpush_env.vector_env import make_batched

MODELS = Path(__file__).resolve().parents[1] / "models"
RUN_DIRS = sorted(p.parent for p in MODELS.rglob(RUN_FILE) if "best" not in p.parts)


def stored_rows(run_dir: Path):
    """(suite name, rows) of the run's stored test-suite CSV, or None."""
    found = sorted(run_dir.glob("eval_*_test.csv"))
    if not found:
        return None
    with found[0].open() as f:
        rows = list(csv.DictReader(f))
    return found[0].stem[len("eval_"):].replace("_test", "/test"), rows


FOLDER_RUNS = sorted({(p.parent if p.name.startswith(SEED_PREFIX) else p): p
                      for p in reversed(RUN_DIRS)}.values())  # one run per folder: a sweep's first seed
# BC stores summaries only; a hard-suite run's 300-step episodes in its kind's world (44-76
# contact rows) took 4-10 s each to replay: its env is checked against the Gymnasium one instead
# (tests/test_hard_rl.py)
FIRST_RUNS = [r for r in FOLDER_RUNS if stored_rows(r) and not r.parent.name.startswith("hard_")]


def test_there_are_stored_models():
    """Every folder of models/ is a stored run or a sweep of them (so the test below loads it)."""
    training = {p.parent for p in MODELS.glob("**/progress.csv") if not (p.parent / RUN_FILE).is_file()}  # under way
    folders = sorted(d for d in MODELS.iterdir() if d.is_dir() and not training & {d, *d.iterdir()})
    assert [d.name for d in folders if not any(r == d or r.parent == d for r in RUN_DIRS)] == []
    assert len(folders) >= 50 and len(RUN_DIRS) >= 150 and len(FIRST_RUNS) >= 10


@pytest.mark.parametrize("run_dir", FOLDER_RUNS, ids=lambda p: str(p.relative_to(MODELS)))
def test_stored_model_loads_and_acts(run_dir):
    agent = load_agent(run_dir)
    run = json.loads((run_dir / RUN_FILE).read_text())
    assert (agent.env_id, agent.rho) == (run.get("env_id", agent.env_id), run.get("rho", agent.rho))
    if agent.env_id == HARD_ID:  # no preset of its own: a batch at a test task of its kind
        _, obs = hard_batch([make_task(get_suite(f"hard_{agent.hard_kind}/test", 1).seeds[0])], agent.obs_type)
    else:
        env = make_batched(preset_of(agent.env_id), 1, rho=agent.rho, obs_type=agent.obs_type)
        env.seed(0)
        obs, _ = env.reset()
    agent.reset()
    action = np.asarray(agent.act(obs))
    assert action.shape == (1, 2) and np.all(np.abs(action) <= 1.0)


@pytest.mark.parametrize("run_dir", FIRST_RUNS, ids=lambda p: str(p.relative_to(MODELS)))
def test_stored_model_replays_its_first_test_task(run_dir):
    """One run per stored folder (a sweep: its first seed): the first task of its stored
    test-suite CSV to the same outcome (success, steps; coverage to rounding, as the stored
    numbers came from a batch of 100 tasks), at the rho its evaluation ran at."""
    stored = stored_rows(run_dir)
    agent = load_agent(run_dir, csv_iterate(run_dir))
    row = run_suite(agent, get_suite(stored[0], 1), rho=csv_entry(run_dir).get("rho", agent.rho))[0]
    first = stored[1][0]
    assert row["seed"] == int(first["seed"])
    assert row["success"] == (first["success"] == "True")
    assert row["steps"] == int(first["steps"])
    assert row["final_coverage"] == pytest.approx(float(first["final_coverage"]), abs=1e-4)


def csv_entry(run_dir: Path) -> dict:
    """The per-seed entry of the ``logpush evaluate`` summary.json beside the run (or beside its
    sweep) that names it, or {} (the training's own CSV)."""
    for folder in (run_dir, run_dir.parent):
        path = folder / "summary.json"
        if path.is_file():
            for entry in json.loads(path.read_text()).get("per_seed", []):
                if Path(entry.get("model", "")).name == run_dir.name:
                    return entry
    return {}


def csv_iterate(run_dir: Path) -> str:
    """The iterate whose actions made the run's stored test CSV: the one its evaluation names
    (``csv_entry``), else the last."""
    return "chosen" if csv_entry(run_dir).get("iterate") == "best" else "last"


def absolute_paths(value) -> list:
    """The strings in a JSON value that are absolute file paths."""
    if isinstance(value, dict):
        return [p for v in value.values() for p in absolute_paths(v)]
    if isinstance(value, list):
        return [p for v in value for p in absolute_paths(v)]
    return [value] if isinstance(value, str) and value.startswith("/") else []


def test_stored_results_name_no_path_of_the_machine_that_made_them():
    found = {str(p.relative_to(MODELS)): absolute_paths(json.loads(p.read_text())) for p in MODELS.rglob("*.json")}
    assert {k: v for k, v in found.items() if v} == {}
