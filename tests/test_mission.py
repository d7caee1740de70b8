"""Both missions, as a newcomer runs them (on one task and a few stored learners, to stay
short, from a folder of their own): the table printed with every method, the side-by-side picture and GIF written, and
in gym-pusht the table in LeRobot's metrics and the pictures from gym-pusht's own frames."""
import json

import numpy as np
import pytest
from PIL import Image

from logpush_env.cli import main


def table_rows(printed: str) -> dict:
    """method -> cells of the markdown table that the mission prints."""
    lines = [line for line in printed.splitlines() if line.startswith("| ") and not line.startswith("| method")]
    header = next(line for line in printed.splitlines() if line.startswith("| method"))
    keys = [k.strip() for k in header.strip("|").split("|")]
    return {cells[0]: dict(zip(keys, cells)) for cells in ([c.strip() for c in line.strip("|").split("|")] for line in lines)}


@pytest.mark.parametrize("world, methods, metric", [
    ("logpush", ["shac", "dagger student"], "success_rate"),
    ("gym-pusht", ["shac", "student of shac best"], "pc_success"),
])
def test_mission_prints_every_method_and_draws_them(world, methods, metric, tmp_path, capsys, monkeypatch):
    """Run from a folder other than the checkout: the stored models are found all the same."""
    pytest.importorskip("gym_pusht") if world == "gym-pusht" else None
    monkeypatch.chdir(tmp_path)
    executor = ["--executor", "local"] if world == "gym-pusht" else ["--workers", "1"]  # and a spawned worker
    main(["mission", "--world", world, "--tasks", "1", "--methods", *methods, "--out", str(tmp_path), "--no-progress",
          *executor])
    printed = capsys.readouterr().out
    rows = table_rows(printed.split("\n{")[0])
    assert sorted(rows) == sorted(methods) and all(metric in row for row in rows.values())
    files = json.loads("{" + printed.split("\n{", 1)[1])["files"]
    with Image.open(files["side_by_side"]) as picture:
        assert picture.format == "PNG"
    with Image.open(files["side_by_side_gif"]) as gif:
        assert gif.format == "GIF" and gif.n_frames > 1
        frame = np.array(gif.convert("RGB"))
    if world == "gym-pusht":  # gym-pusht's own frame: its light-green goal T is in it
        assert np.any(np.all(np.abs(frame.astype(int) - (144, 238, 144)) < 12, axis=-1))


def test_the_gym_pusht_mission_without_gym_pusht_names_its_extra(cli_error, monkeypatch):
    from agents.compare import mission

    monkeypatch.setattr(mission, "installed", lambda module: module != "gym_pusht")
    assert "needs the `gym` extra (gym-pusht not installed): pip install -e '.[gym]'" in cli_error(
        ["mission", "--world", "gym-pusht", "--tasks", "1"])


HIDE_EXTRAS = '''import sys


class Hide:  # the optional extras, as after `pip install -e .` alone
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {"diffusers", "equinox", "optax", "rejax", "gymnax", "flax", "sb3_contrib", "zarr"}:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)


sys.meta_path.insert(0, Hide())
'''


def test_the_mission_with_the_base_install_alone_runs_the_rows_it_can(tmp_path):
    """With the extras hidden, the rows that need one are skipped, each in one line naming
    its extra, and the others run (the student of SHAC, a torch network, needs no extra), run
    from a folder other than the checkout."""
    import os
    import subprocess
    import sys

    (tmp_path / "sitecustomize.py").write_text(HIDE_EXTRAS)
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    done = subprocess.run([sys.executable, "-m", "logpush_env.cli", "mission", "--tasks", "1", "--methods", "shac",
                           "diffusion", "dagger student", "--executor", "local", "--no-progress", "--out",
                           str(tmp_path / "out")], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.splitlines()[:2] == [
        "skipping shac: its learner (shac) needs the `learn` extra (equinox, optax not installed): "
        "pip install -e '.[learn]'",
        "skipping diffusion: its learner (diffusion) needs the `diffusion` extra (diffusers not installed): "
        "pip install -e '.[diffusion]'"]
    assert sorted(table_rows(done.stdout.split("\n{")[0])) == ["dagger student"]
