"""Long work survives a kill: real SIGKILLs at random moments of short runs, then the same
command again; nothing written before the kill is corrupt, and where the learner is
deterministic the result equals an uninterrupted run's."""
import csv
import json
import os
import sys

import numpy as np
import pytest

from agents import checkpoints
from agents.first_order.train import train

BOX = "logpush_env/PushBox-v0"
TINY = dict(n_envs=4, window=4, hidden=(8,), critic_hidden=(8,), critic_iters=1, critic_batches=2)
SHAC = dict(timesteps=8 * 16, eval_freq=32, n_eval_tasks=1)


def rows(path, drop=()):
    with open(path, newline="") as f:
        table = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if k not in drop} for r in table]


def test_shac_killed_at_random_moments_resumes_to_the_same_actor_to_the_bit(tmp_path, kill_and_rerun):
    whole = tmp_path / "whole"
    train("shac", BOX, SHAC["timesteps"], whole, overrides=TINY, seed=3, eval_freq=SHAC["eval_freq"],
          n_eval_tasks=SHAC["n_eval_tasks"], progress=False)
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "logpush_env.cli", "train", "--algo", "shac", "--env", BOX, "--seed", "3",
            "--timesteps", str(SHAC["timesteps"]), "--eval-freq", str(SHAC["eval_freq"]), "--eval-tasks",
            str(SHAC["n_eval_tasks"]), "--out", str(out), "--no-progress"]
    argv += [a for k, v in TINY.items() for a in ("--hp", f"{k}={v!r}")]
    killed = kill_and_rerun(argv, out / checkpoints.CHECKPOINT_FILE, 1, seed=0)
    assert killed >= 1
    summary = train("shac", BOX, SHAC["timesteps"], out, overrides=TINY, seed=3, eval_freq=SHAC["eval_freq"],
                    n_eval_tasks=SHAC["n_eval_tasks"], progress=False)
    assert summary["env_steps"] == SHAC["timesteps"]
    assert (out / "actor.eqx").read_bytes() == (whole / "actor.eqx").read_bytes()
    assert (out / "best" / "actor.eqx").read_bytes() == (whole / "best" / "actor.eqx").read_bytes()
    assert rows(out / "progress.csv") == rows(whole / "progress.csv")
    assert rows(out / "evaluations.csv", drop=("wall_time_s",)) == rows(whole / "evaluations.csv", drop=("wall_time_s",))
    again = train("shac", BOX, SHAC["timesteps"], out, overrides=TINY, seed=3, eval_freq=SHAC["eval_freq"],
                  n_eval_tasks=SHAC["n_eval_tasks"], progress=False)
    assert again == json.loads(json.dumps(summary))  # a finished run is kept as it is


def test_a_rerun_with_other_settings_or_a_corrupt_checkpoint_is_refused_by_name(tmp_path, cli_error):
    out = tmp_path / "run"
    train("shac", BOX, 32, out, overrides=TINY, seed=0, eval_freq=16, n_eval_tasks=2, progress=False)
    with pytest.raises(ValueError, match="its seed was 0, now 1"):
        train("shac", BOX, 32, out, overrides=TINY, seed=1, eval_freq=16, n_eval_tasks=2, progress=False)
    error = cli_error(["train", "--algo", "shac", "--env", BOX, "--timesteps", "64", "--eval-freq", "16",
                       "--eval-tasks", "2", "--out", str(out), "--no-progress"]
                      + [a for k, v in TINY.items() for a in ("--hp", f"{k}={v!r}")])
    assert "its timesteps was 32, now 64" in error
    (out / checkpoints.CHECKPOINT_FILE).write_bytes(b"\x80\x05garbage")
    with pytest.raises(ValueError, match="checkpoint.pkl' is unreadable"):
        train("shac", BOX, 32, out, overrides=TINY, seed=0, eval_freq=16, n_eval_tasks=2, progress=False)


def test_checkpoint_writes_are_atomic(tmp_path, monkeypatch):
    path = tmp_path / checkpoints.CHECKPOINT_FILE
    checkpoints.save(path, {"seed": 0}, {"step": 1})

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # the process dies after the temporary file, before the rename

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        checkpoints.save(path, {"seed": 0}, {"step": 2})
    monkeypatch.undo()
    assert checkpoints.load(path, {"seed": 0})["step"] == 1


SB3 = {"ppo": ["n_steps=32", "batch_size=128", "n_epochs=2"],
       "sac": ["learning_starts=64", "batch_size=32", "buffer_size=10000", "policy_kwargs={'net_arch': [16]}"]}


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_sb3_killed_at_random_moments_resumes_to_the_full_budget(tmp_path, kill_and_rerun, algo):
    """Counts, not bits (SB3's episodes in flight restart): the rerun ends at the budget with
    one evaluation per point, every file loads, and SAC's replay buffer holds every transition."""
    from stable_baselines3.common.save_util import load_from_pkl

    from agents.models import load_agent
    from agents.rl.train import train as train_sb3

    out, steps = tmp_path / algo, 512
    argv = [sys.executable, "-m", "logpush_env.cli", "train", "--algo", algo, "--env", BOX, "--timesteps", str(steps),
            "--n-envs", "4", "--eval-freq", "128", "--eval-tasks", "1", "--checkpoint-freq", "64", "--out", str(out),
            "--no-progress"] + [a for hp in SB3[algo] for a in ("--hp", hp)]
    assert kill_and_rerun(argv, out / checkpoints.CHECKPOINT_FILE, 1, seed=1) >= 1
    from agents.rl.hyperparams import parse_overrides

    summary = train_sb3(algo, BOX, steps, out, n_envs=4, eval_freq=128, n_eval_tasks=1, checkpoint_freq=64,
                        progress=False, overrides=parse_overrides(SB3[algo]))
    assert summary["env_steps"] == steps
    assert [int(r["timesteps"]) for r in rows(out / "evaluations.csv")] == [128, 256, 384, 512]
    assert len(list(out.glob("resume_*"))) == 1
    agent = load_agent(out)
    assert agent.act(np.zeros((1, 4), np.float32)).shape == (1, 2)
    if algo == "sac":
        folder = next(out.glob("resume_*"))
        assert load_from_pkl(folder / "replay_buffer.pkl").size() == steps // 4


@pytest.fixture(scope="module")
def teacher_data(tmp_path_factory):
    """Six push-T teacher demonstrations (no frames): a dataset a subprocess can read."""
    from agents.teaching.teacher import teacher_demos

    out = tmp_path_factory.mktemp("teacher")
    teacher_demos("models/pusht_shac/seed_0", 6, out, max_steps=60, images=False, batch=6, progress=False)
    return out


IMITATION = {"bc": dict(epochs=8, hidden=(16,), batch_size=32),
             "diffusion": dict(epochs=6, n_obs_steps=2, horizon=4, execute=2, down_dims=(16,), step_dim=8,
                               train_steps=10, batch_size=32, warmup_steps=4)}


@pytest.mark.parametrize("algo", ["bc", "diffusion"])
def test_imitation_killed_at_random_moments_resumes_to_the_same_weights_to_the_bit(tmp_path, kill_and_rerun,
                                                                                   teacher_data, algo):
    import torch

    from agents.imitation.bc import train_bc
    from agents.imitation.diffusion import train_diffusion

    learn = {"bc": train_bc, "diffusion": train_diffusion}[algo]
    settings = IMITATION[algo]
    learn(teacher_data, tmp_path / "whole", progress=False, **settings)
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "logpush_env.cli", "train", "--algo", algo, "--dataset", str(teacher_data),
            "--out", str(out), "--no-progress"] + [a for k, v in settings.items() for a in ("--hp", f"{k}={v!r}")]
    assert kill_and_rerun(argv, out / checkpoints.CHECKPOINT_FILE, 1, seed=2) >= 1
    summary = learn(teacher_data, out, progress=False, **settings)
    whole, resumed = torch.load(tmp_path / "whole" / "model.pt"), torch.load(out / "model.pt")
    assert all(torch.equal(whole[k], resumed[k]) for k in whole)
    assert summary["samples"] > 0 and (out / "run.json").is_file()


def test_demos_killed_at_random_moments_keep_their_episodes_and_finish(tmp_path, kill_and_rerun):
    """Planner demonstrations: the rerun keeps the journaled episodes, plans the rest, and
    writes the same dataset as an uninterrupted run (IPOPT is deterministic); no zarr file is
    ever half-written (each is renamed into place when whole)."""
    from agents.imitation.datasets import read_zarr
    from agents.imitation.demos import make_demos

    settings = dict(rho=1e-4, max_steps=30, images=False, progress=False)
    whole = make_demos("box", 2, tmp_path / "whole", **settings)
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "logpush_env.cli", "demos", "--preset", "box", "--episodes", "2", "--rho", "1e-4",
            "--max-steps", "30", "--no-images", "--no-progress", "--out", str(out)]
    assert kill_and_rerun(argv, out / "journal" / "record.pkl", 1, seed=3) >= 1
    assert not (out / "demos.zarr").exists() or read_zarr(out / "demos.zarr").n_episodes == whole["successes"]
    summary = make_demos("box", 2, out, **settings)
    assert summary["episodes"] == 2 and summary["failed_seeds"] == whole["failed_seeds"] and whole["successes"] >= 1
    assert not (out / "journal").exists() and not list(out.glob("*.tmp"))
    for name in whole["files"]:
        a, b = read_zarr(tmp_path / "whole" / name, images=False), read_zarr(out / name, images=False)
        assert list(a.meta["seed"]) == list(b.meta["seed"]) and a.n_episodes == b.n_episodes
        if a.n_episodes:
            np.testing.assert_array_equal(a.data["state"], b.data["state"])


def test_a_rerun_of_demos_with_other_arguments_is_refused(tmp_path, monkeypatch):
    """A run killed after its episodes (the journal stays) and rerun with another argument."""
    import agents.imitation.demos as demos
    import agents.teaching.teacher as teacher

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    for module in (demos, teacher):
        monkeypatch.setattr(module, "write_demo_files", killed)
    with pytest.raises(KeyboardInterrupt):
        demos.make_demos("box", 1, tmp_path / "p", rho=1e-4, max_steps=2, images=False, progress=False)
    with pytest.raises(KeyboardInterrupt):
        teacher.teacher_demos("models/pusht_shac/seed_0", 2, tmp_path / "t", max_steps=5, images=False, batch=2,
                              progress=False)
    monkeypatch.undo()
    with pytest.raises(ValueError, match="its max_steps was 2, now 3"):
        demos.make_demos("box", 1, tmp_path / "p", rho=1e-4, max_steps=3, images=False, progress=False)
    with pytest.raises(ValueError, match="its batch was 2, now 3"):
        teacher.teacher_demos("models/pusht_shac/seed_0", 2, tmp_path / "t", max_steps=5, images=False, batch=3,
                              progress=False)
    kept = teacher.teacher_demos("models/pusht_shac/seed_0", 2, tmp_path / "t", max_steps=5, images=False, batch=2,
                                 progress=False)  # the journaled batch, not rolled out again
    assert kept["episodes"] == 2 and not (tmp_path / "t" / "journal").exists()


def test_a_comparison_killed_at_random_moments_keeps_its_finished_jobs(tmp_path, kill_and_rerun):
    """Stored SHAC seeds on box tasks, one task per job: the rerun keeps the journaled jobs
    and its results equal an uninterrupted run's (but for the compute column)."""
    from agents.compare.compare import compare

    settings = dict(preset="box", tasks=4, sweep=(1e-3,), sweep_tasks=1, methods=("shac",), tasks_per_job=1,
                    max_steps=60, progress=False)
    compare(out=tmp_path / "whole", **settings)
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "logpush_env.cli", "compare", "--preset", "box", "--tasks", "4", "--sweep", "1e-3",
            "--sweep-tasks", "1", "--methods", "shac", "--tasks-per-job", "1", "--max-steps", "60", "--no-progress",
            "--out", str(out)]
    assert kill_and_rerun(argv, out / "journal" / "record.pkl", 1, seed=4) >= 1
    compare(out=out, **settings)
    assert not (out / "journal").exists() and not list(out.glob("*.tmp*"))
    drop = ("compute_s",)
    assert rows(out / "results.csv", drop) == rows(tmp_path / "whole" / "results.csv", drop)


def test_a_sweep_rerun_keeps_finished_seeds_and_trains_the_missing_one(tmp_path):
    from agents.first_order.sweep import sweep

    kwargs = dict(overrides=TINY, eval_freq=32, n_eval_tasks=1, progress=False)
    sweep("shac", BOX, 32, tmp_path, [0, 1], **kwargs)
    kept = (tmp_path / "seed_0" / "actor.eqx").stat().st_mtime_ns
    lost = (tmp_path / "seed_1" / "actor.eqx").read_bytes()
    for path in (tmp_path / "seed_1").iterdir():  # seed 1 killed before its first checkpoint
        if path.is_file():
            path.unlink()
    summary = sweep("shac", BOX, 32, tmp_path, [0, 1], **kwargs)
    assert [r["seed"] for r in summary["runs"]] == [0, 1]
    assert (tmp_path / "seed_0" / "actor.eqx").stat().st_mtime_ns == kept
    assert (tmp_path / "seed_1" / "actor.eqx").read_bytes() == lost
