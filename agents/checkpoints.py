"""Checkpoints that a kill cannot corrupt, and the check that a rerun is the same run.

A learner writes one pickle file (``save``): to a temporary name first, then renamed over
the old one, so a SIGKILL at any moment leaves the previous checkpoint or the new one,
never half of either.  It holds a ``record`` of what fixes the run (learner, env, seed,
budget, hyperparameters); ``load`` gives the checkpoint back only when the rerun's record
is the same, and otherwise a ValueError that names the first setting that differs, or the
file that cannot be read and why.
"""
from __future__ import annotations

import os
import pickle
from pathlib import Path

CHECKPOINT_FILE = "checkpoint.pkl"


def save(path, record: dict, state: dict) -> Path:
    """Write ``{"record": record, **state}`` to ``path`` atomically (temporary name, then rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        pickle.dump({"record": record, **state}, f, protocol=pickle.HIGHEST_PROTOCOL)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def load(path, record: dict) -> dict | None:
    """The checkpoint at ``path`` (None where there is none) when it was written by the run
    that ``record`` describes; a ValueError names a differing setting or an unreadable file."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with path.open("rb") as f:
            checkpoint = pickle.load(f)
        stored = checkpoint["record"]
    except Exception as error:  # a truncated or foreign file raises any of several types
        raise ValueError(f"cannot resume: checkpoint {str(path)!r} is unreadable ({type(error).__name__}: {error})")
    difference = _first_difference(stored, record)
    if difference is not None:
        key, was, now = difference
        raise ValueError(f"cannot resume in {str(path.parent)!r}: its {key} was {was!r}, now {now!r} "
                         "(rerun with the same arguments, or use a new --out)")
    return checkpoint


def _first_difference(was: dict, now: dict, prefix: str = ""):
    """(dotted key, old value, new value) of the first setting that differs, or None."""
    for key in sorted(set(was) | set(now), key=str):
        a, b = was.get(key), now.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            inner = _first_difference(a, b, f"{prefix}{key}.")
            if inner is not None:
                return inner
        elif a != b:
            return f"{prefix}{key}", a, b
    return None


def torch_training(model, optimizer, schedule, generator, **more) -> dict:
    """What a torch learner's checkpoint holds: the weights, the optimiser's and the learning
    rate schedule's states, the random generator's state, and ``more``."""
    return {"model": model.state_dict(), "optimizer": optimizer.state_dict(), "schedule": schedule.state_dict(),
            "generator": generator.get_state(), **more}


def restore_torch_training(checkpoint: dict, model, optimizer, schedule, generator) -> None:
    """Load ``torch_training``'s states back into the same objects, freshly built."""
    model.load_state_dict(checkpoint["model"])
    optimizer.load_state_dict(checkpoint["optimizer"])
    schedule.load_state_dict(checkpoint["schedule"])
    generator.set_state(checkpoint["generator"])


def write_text(path, text: str) -> Path:
    """Write a results file atomically (temporary name, then rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def replace_folder(tmp, path) -> Path:
    """Move the finished folder ``tmp`` to ``path``, the old one at ``path`` removed first (a
    kill in between leaves no folder, which the command's journal makes again)."""
    import shutil

    tmp, path = Path(tmp), Path(path)
    if path.exists():
        shutil.rmtree(path)
    os.replace(tmp, path)
    return path


class Journal:
    """The finished jobs of a long command (episodes, task chunks), one atomic file each in
    ``folder``, written under the command's ``record``: a rerun with the same record gets
    them back (``done``) and runs only the others; another record is refused by name."""

    def __init__(self, folder, record: dict):
        self.folder, self.record = Path(folder), record
        self.folder.mkdir(parents=True, exist_ok=True)
        if load(self.folder / "record.pkl", record) is None:
            save(self.folder / "record.pkl", record, {})

    def done(self) -> dict:
        """key -> result of every finished job."""
        return {p.stem: load(p, self.record)["result"] for p in sorted(self.folder.glob("job_*.pkl"))}

    def add(self, key: str, result) -> None:
        save(self.folder / f"{key}.pkl", self.record, {"result": result})

    def close(self) -> None:
        """Remove the journal once the command's files are written."""
        import shutil

        shutil.rmtree(self.folder, ignore_errors=True)
