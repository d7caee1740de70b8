"""Teacher demonstrations: a stored agent's batched rollouts in the dataset layout."""
import json

import numpy as np

from agents.imitation.datasets import read_zarr, replay
from agents.models import load_agent

TEACHER = "models/pusht_shac/seed_0"


def test_teacher_labels_are_the_teachers_own_actions(tmp_path, capsys, cli_error):
    from logpush_env.cli import main

    main(["demos", "--expert", TEACHER, "--episodes", "5", "--batch", "3", "--max-steps", "40", "--no-images",
          "--out", str(tmp_path), "--no-progress"])
    summary = json.loads(capsys.readouterr().out)
    assert summary["episodes"] == 5 and summary["planner"] == "teacher" and summary["preset"] == "pusht"
    assert summary["teacher_iterate"] == "best"  # the actor chosen on the validation suite
    agent = load_agent(TEACHER)
    kept = 0
    for name in ("demos.zarr", "failed.zarr"):
        if name not in summary["files"]:
            continue
        data = read_zarr(tmp_path / name, images=False)
        if data.n_episodes == 0:  # written empty: every episode went to the other file
            continue
        assert list(data.meta["seed"]) == sorted(data.meta["seed"]) and all(s >= 3_000_000 for s in data.meta["seed"])
        q = data.data["state"]
        obs = np.column_stack([q[:, :4], np.cos(q[:, 4]), np.sin(q[:, 4])]).astype(np.float32)
        np.testing.assert_allclose(data.data["action"], agent.act(obs), atol=1e-6)
        for i in range(data.n_episodes):  # the stored actions replayed in the env give the stored states
            states = replay(data, i)
            np.testing.assert_allclose(states[:-1], data.episode(i)["state"], atol=1e-9)
        kept += data.n_episodes
    assert kept == 5
    assert "--preset" in cli_error(["demos", "--expert", TEACHER, "--preset", "box", "--episodes", "1",
                                    "--out", str(tmp_path / "x")])
    assert "--expert" in cli_error(["demos", "--episodes", "1", "--out", str(tmp_path / "y")])
