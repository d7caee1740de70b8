"""DAgger students of a stored teacher: the teacher labels every visited state with its own
action, the mixture follows its schedule, runs resume where they stopped, and the
gym-pusht-style frames are gym-pusht's."""
import json
import pickle

import numpy as np
import pytest
import torch

from agents.imitation.student_policy import StudentAgent, StudentPolicy
from agents.models import load_agent
from agents.teaching.student_training import collect, mixture_beta, train_student
from logpush_env.raster import render_frames

TEACHER = "models/pusht_shac/seed_0"
SEEDS = list(range(3_000_000, 3_000_006))


def state_obs(configs) -> np.ndarray:
    return np.column_stack([configs[:, :4], np.cos(configs[:, 4]), np.sin(configs[:, 4])]).astype(np.float32)


def test_teacher_labels_every_visited_state_with_its_own_action():
    teacher = load_agent(TEACHER)
    data = collect(teacher, None, "pusht", "pixels", SEEDS, teacher.rho, 1.0, 25, np.random.default_rng(0))
    n = len(data["labels"])
    assert n == data["steps"] == data["teacher_steps"] and 6 <= n <= 6 * 25
    np.testing.assert_allclose(data["labels"], teacher.act(state_obs(data["configs"])), atol=1e-6)
    frames = render_frames(teacher_params(teacher), data["configs"], data["goals"][0])
    assert np.array_equal(data["obs"], frames)  # what the student saw: the frame of the labelled state


def teacher_params(teacher):
    from logpush_env.params import preset

    return preset("pusht", rho=teacher.rho)


def test_the_mixture_follows_its_schedule():
    assert [mixture_beta(r, 1.0, 0.5) for r in range(4)] == [1.0, 0.5, 0.25, 0.125]
    assert mixture_beta(2, 0.8, 1.0) == 0.8
    teacher = load_agent(TEACHER)
    torch.manual_seed(0)
    student = StudentAgent(StudentPolicy("state", 6, (16,), 4, 0), "state", teacher.env_id, teacher.rho)
    for beta in (0.0, 0.3, 1.0):
        data = collect(teacher, student, "pusht", "state", SEEDS, teacher.rho, beta, 40, np.random.default_rng(1))
        share, n = data["teacher_steps"] / data["steps"], data["steps"]
        assert abs(share - beta) <= 4.0 * np.sqrt(beta * (1 - beta) / n) + 1e-12, (beta, share, n)
        np.testing.assert_allclose(data["labels"], teacher.act(data["obs"]), atol=1e-6)


TINY = dict(rounds=2, episodes=3, max_steps=20, updates=4, batch_size=16, hidden=(16,), polish=3, eval_tasks=0)


def test_student_trains_resumes_and_refuses_other_settings(tmp_path):
    whole = train_student(TEACHER, tmp_path / "whole", progress=False, **TINY)
    assert [h["round"] for h in whole["history"]] == [0, 1, "polish"] and whole["history"][0]["teacher_share"] == 1.0
    half = tmp_path / "half"
    train_student(TEACHER, half, progress=False, **{**TINY, "rounds": 1})
    with pytest.raises(ValueError, match="its episodes was 3, now 4"):
        train_student(TEACHER, half, progress=False, **{**TINY, "episodes": 4})
    grown = train_student(TEACHER, half, progress=False, **TINY)  # one more round, then polished again
    assert [h["round"] for h in grown["history"]] == [0, "polish", 1, "polish"]
    assert grown["history"][2]["tasks"] == whole["history"][1]["tasks"]  # the next tasks, as in the whole run
    assert grown["samples"] == grown["history"][0]["new_samples"] + grown["history"][2]["new_samples"]
    with pytest.raises(ValueError, match="rounds must be at least the 2 rounds already run"):
        train_student(TEACHER, half, progress=False, **{**TINY, "rounds": 1})
    agent = load_agent(tmp_path / "whole")
    assert agent.act(np.zeros(6, np.float32)).shape == (2,) and agent.act(np.zeros((3, 6), np.float32)).shape == (3, 2)
    run = json.loads((tmp_path / "whole" / "run.json").read_text())
    assert run["algo"] == "dagger" and run["teacher"] == "pusht_shac/seed_0" and run["samples"] == whole["samples"]


def test_a_run_killed_at_random_points_resumes_to_the_uninterrupted_result(tmp_path, kill_and_rerun):
    """SIGKILL a real training process at a random moment after its first checkpoint,
    rerunning the same command; the final student equals an uninterrupted run's."""
    import sys

    settings = {**TINY, "rounds": 3, "updates": 40}
    whole = tmp_path / "whole"
    train_student(TEACHER, whole, progress=False, **settings)
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "logpush_env.cli", "train", "--algo", "dagger", "--expert", TEACHER, "--out", str(out),
            "--no-progress"] + [a for k, v in settings.items() for a in ("--hp", f"{k}={v!r}")]
    assert kill_and_rerun(argv, out / "checkpoint.pkl", 1, seed=0) >= 1
    pickle.load((out / "checkpoint.pkl").open("rb"))  # whatever the kill hit, the checkpoint reads
    resumed = train_student(TEACHER, out, progress=False, **settings)
    assert [h["round"] for h in resumed["history"]] == [0, 1, 2, "polish"]
    a, b = torch.load(whole / "model.pt"), torch.load(out / "model.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_corrupt_checkpoint_is_named(tmp_path):
    (tmp_path / "checkpoint.pkl").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="checkpoint .*checkpoint.pkl.* is unreadable"):
        train_student(TEACHER, tmp_path, progress=False, **TINY)


def test_cli_needs_an_expert_for_dagger(cli_error, tmp_path):
    assert "--expert" in cli_error(["train", "--algo", "dagger", "--out", str(tmp_path)])
    assert "--expert" in cli_error(["train", "--algo", "bc", "--expert", TEACHER, "--dataset", "x", "--out", str(tmp_path)])
    assert "obs_type 'rgb'" in cli_error(["train", "--algo", "dagger", "--expert", TEACHER, "--obs-type", "rgb",
                                          "--out", str(tmp_path)])


def test_polish_ends_with_a_learning_rate_of_zero_and_may_be_added_to_a_finished_run(tmp_path):
    train_student(TEACHER, tmp_path, progress=False, **{**TINY, "polish": 0})
    before = torch.load(tmp_path / "model.pt")
    polished = train_student(TEACHER, tmp_path, progress=False, **{**TINY, "polish": 5})
    assert polished["history"][-1] == {**polished["history"][-1], "round": "polish", "updates": 5}
    after = torch.load(tmp_path / "model.pt")
    assert any(not torch.equal(before[k], after[k]) for k in before)
    state = pickle.load((tmp_path / "checkpoint.pkl").open("rb"))
    assert state["polished"] == 5 and state["optimizer"]["param_groups"][0]["lr"] == 0.0
    again = train_student(TEACHER, tmp_path, progress=False, **{**TINY, "polish": 5})
    assert len(again["history"]) == len(polished["history"])  # polished once
