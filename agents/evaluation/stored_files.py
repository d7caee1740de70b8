"""What is wrong with a stored model's files: ``read_json`` reads a JSON file or names it in
a ValueError, and ``damage(folder)`` says, in one line, which stored file in ``folder`` does
not read whole and why (a truncated copy, a file that is not of its kind), or None.  Each
kind is read by its structure alone, never by running it: JSON parsed, zip archives (torch's
``.pt``, SB3's ``.zip``, numpy's ``.npz``) tested member by member, equinox's ``.eqx`` (numpy
arrays one after another) read to its end, pickles' opcodes walked to their STOP, flax's
``.msgpack`` unpacked whole."""
from __future__ import annotations

import json
import pickletools
import zipfile
from pathlib import Path

import numpy as np


def read_json(path) -> dict:
    """The JSON object in the file ``path``; a ValueError names the file where it is not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path} is not JSON: {error}") from None


def _json_problem(path: Path) -> str | None:
    try:
        read_json(path)
    except ValueError as error:
        return str(error)
    return None


def _zip_problem(path: Path) -> str | None:
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
    except (zipfile.BadZipFile, EOFError, OSError) as error:
        return f"{path} is damaged: not a whole zip archive (truncated?): {error}"
    return f"{path} is damaged: its member {bad!r} fails its checksum" if bad else None


def _arrays_problem(path: Path) -> str | None:
    size = path.stat().st_size
    with path.open("rb") as f:
        while (start := f.tell()) < size:
            try:
                np.load(f, allow_pickle=False)
            except (ValueError, EOFError, OSError) as error:
                return f"{path} is damaged: the array at byte {start} of its {size} is cut short (truncated?): {error}"
    return None


def _pickle_problem(path: Path) -> str | None:
    try:
        for _ in pickletools.genops(path.read_bytes()):
            pass
    except ValueError as error:
        return f"{path} is damaged: not a whole pickle (truncated?): {error}"
    return None


def _msgpack_problem(path: Path) -> str | None:
    try:
        import msgpack  # flax's: without the `rl` extra the file is not read (nor loaded) at all
    except ImportError:
        return None
    try:
        msgpack.unpackb(path.read_bytes(), strict_map_key=False)
    except ValueError as error:
        return f"{path} is damaged: not a whole msgpack message (truncated?): {error}"
    return None


READERS = {".json": _json_problem, ".pt": _zip_problem, ".zip": _zip_problem, ".npz": _zip_problem,
           ".eqx": _arrays_problem, ".pkl": _pickle_problem,
           ".msgpack": _msgpack_problem}  # by suffix: the stored files a model loads from


def damage(folder) -> str | None:
    """The first stored file under ``folder`` (by path) that does not read whole, said in one
    line naming it and what is wrong; None where every one reads."""
    for path in sorted(Path(folder).rglob("*")):
        problem = READERS[path.suffix](path) if path.suffix in READERS and path.is_file() else None
        if problem:
            return problem
    return None
