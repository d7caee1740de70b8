"""Planner demonstrations in the zarr replay-buffer layout and as a LeRobotDataset: round
trip, replay, bad input."""
import builtins
import json

import numpy as np
import pytest

pytest.importorskip("zarr")

from agents.imitation.datasets import EPISODE_FIELDS, ZarrWriter, read_zarr, replay  # noqa: E402
from agents.imitation.demos import make_demos, solve_episode  # noqa: E402
from agents.imitation.lerobot_export import lerobot_dataset_class, write_lerobot  # noqa: E402
from agents.evaluation.suites import get_suite  # noqa: E402
from logpush_env.params import preset  # noqa: E402
from logpush_env.rendering import block_polygon  # noqa: E402

# one xdist worker runs this module (--dist loadgroup): its module fixtures and compiles are made once
pytestmark = pytest.mark.xdist_group("datasets")

BOX = "logpush_env/PushBox-v0"
RHO = 1e-6


@pytest.fixture(scope="module")
def episodes():
    """Two box demonstrations by the IPOPT MPC at near-hard contact (capped at 30 steps)."""
    seeds = get_suite("box/demos", 2).seeds
    return [solve_episode(BOX, seed, RHO, "ipopt", 30, True, {}) for seed in seeds]


@pytest.fixture(scope="module")
def dataset(episodes, tmp_path_factory):
    writer = ZarrWriter(tmp_path_factory.mktemp("demos") / "demos.zarr", {"env_id": BOX, "rho": RHO}, images=True)
    for e in episodes:
        writer.append(e["steps"], **{k: e[k] for k in EPISODE_FIELDS})
    return writer.close()


def test_demos_split_is_disjoint_from_the_evaluation_suites():
    demos = set(get_suite("pusht/demos").seeds)
    assert len(demos) == 200
    assert not demos & set(get_suite("pusht/test").seeds) and not demos & set(get_suite("pusht/validation").seeds)
    with pytest.raises(ValueError, match="n_tasks"):
        get_suite("box/demos", 1_000_001)


def test_two_episodes_round_trip_through_zarr(episodes, dataset):
    data = read_zarr(dataset)
    assert data.n_episodes == 2
    lengths = [len(e["steps"]["action"]) for e in episodes]
    np.testing.assert_array_equal(data.meta["episode_ends"], np.cumsum(lengths))
    for i, e in enumerate(episodes):
        for name, value in e["steps"].items():
            np.testing.assert_array_equal(data.episode(i)[name], value)
        assert data.meta["seed"][i] == e["seed"] and data.meta["success"][i] == e["success"]
        np.testing.assert_array_equal(data.meta["final_state"][i], e["final_state"])
    assert data.data["img"].shape == (sum(lengths), 96, 96, 3) and data.data["img"].dtype == np.uint8
    assert data.data["state"].shape == (sum(lengths), 5) and data.data["keypoint"].shape == (sum(lengths), 4, 2)
    assert "img" not in read_zarr(dataset, images=False).data


def test_the_first_episodes_are_a_dataset_of_their_own(episodes, dataset):
    data = read_zarr(dataset, images=False)
    first = data.first(1)
    assert first.n_episodes == 1 and first.attrs["first_of"] == 2
    for name, value in episodes[0]["steps"].items():
        if name != "img":
            np.testing.assert_array_equal(first.data[name], value)
    assert all(len(v) == 1 for v in first.meta.values())
    for bad in (0, 3, 1.5, True):
        with pytest.raises(ValueError, match="episodes must be an integer in \\[1, 2\\]"):
            data.first(bad)


def test_replay_reproduces_the_states(dataset):
    data = read_zarr(dataset, images=False)
    for i in range(data.n_episodes):
        states = replay(data, i)
        np.testing.assert_allclose(states[:-1], data.episode(i)["state"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(states[-1], data.meta["final_state"][i], rtol=0, atol=1e-12)
        assert np.abs(states[-1] - states[0]).max() > 0.01  # the episode did move something


def test_keypoints_are_the_block_outline_and_targets_are_reached_in_free_space(dataset):
    params = preset("box")
    data = read_zarr(dataset, images=False)
    state, keypoint = data.data["state"], data.data["keypoint"]
    for t in (0, len(state) // 2, len(state) - 1):
        outline = block_polygon(params.boxes, state[t, 2:])
        assert np.abs(np.sort(keypoint[t], axis=0) - np.sort(outline, axis=0)).max() < 1e-12
    ep = data.episode(0)
    moved = np.linalg.norm(ep["state"][1:, 2:4] - ep["state"][:-1, 2:4], axis=1)
    free = np.flatnonzero(moved < 1e-7)  # steps where the block (and so the contact force) stayed ~0
    assert len(free) > 0
    np.testing.assert_allclose(ep["state"][free + 1, :2], ep["target"][free], atol=1e-5)


def test_make_demos_keeps_failures_apart(tmp_path):
    summary = make_demos("box", 1, tmp_path, rho=RHO, max_steps=3, images=False, progress=False)
    assert summary["episodes"] == 1 and summary["failures"] == 1 and summary["failed_seeds"] == [3_000_000]
    assert read_zarr(tmp_path / "demos.zarr").n_episodes == 0
    failed = read_zarr(tmp_path / "failed.zarr")
    assert failed.n_episodes == 1 and not failed.meta["success"][0] and len(failed.data["action"]) == 3
    assert json.loads((tmp_path / "demos.json").read_text())["success_rate"] == 0.0


@pytest.mark.parametrize("kwargs, match", [
    (dict(preset="hexagon"), "preset"),
    (dict(episodes=0), "episodes"),
    (dict(planner="rrt"), "planner"),
    (dict(rho=-1.0), "rho"),
    (dict(max_steps=0), "max_steps"),
    (dict(executor="threads"), "executor"),
])
def test_make_demos_bad_arguments(kwargs, match, tmp_path):
    args = {**dict(preset="box", episodes=1, out=tmp_path, progress=False), **kwargs}
    with pytest.raises(ValueError, match=match):
        make_demos(**args)


def test_reader_bad_input(dataset, tmp_path):
    with pytest.raises(ValueError, match="no dataset"):
        read_zarr(tmp_path / "missing.zarr")
    with pytest.raises(ValueError, match="episode index"):
        read_zarr(dataset, images=False).episode(2)
    writer = ZarrWriter(tmp_path / "x.zarr", {}, images=False)
    with pytest.raises(ValueError, match="step fields"):
        writer.append({"action": np.zeros((2, 2))}, seed=0, goal=np.zeros(3), final_state=np.zeros(5),
                      success=True, planning_time_s=0.0)


@pytest.fixture(scope="module")
def lerobot_dataset(dataset, tmp_path_factory):
    """The two demonstrations written as a LeRobotDataset and loaded back from its root."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HF_HUB_OFFLINE", "1")  # read when huggingface_hub is first imported: no hub access
        try:
            LeRobotDataset = lerobot_dataset_class()
        except ImportError as exc:
            pytest.skip(str(exc))
    root = tmp_path_factory.mktemp("lerobot") / "box"
    write_lerobot(dataset, root, repo_id="logpush/box")
    return LeRobotDataset("logpush/box", root=root)


def test_two_episodes_round_trip_through_lerobot(dataset, lerobot_dataset):
    data = read_zarr(dataset)
    items = [lerobot_dataset[i] for i in range(len(lerobot_dataset))]
    loaded = {k: np.stack([item[k].numpy() for item in items]) for k in items[0] if k != "task"}
    f32 = {k: v.astype(np.float32) for k, v in data.data.items() if k != "img"}
    np.testing.assert_array_equal(loaded["observation.state"], f32["state"][:, :2])
    np.testing.assert_array_equal(loaded["block_pose"], f32["state"][:, 2:])
    for ours, theirs in (("action", "action"), ("target", "target"), ("keypoint", "keypoints")):
        np.testing.assert_array_equal(loaded[theirs], f32[ours])
    image = np.rint(loaded["observation.image"] * 255).astype(np.uint8).transpose(0, 2, 3, 1)  # CHW in [0, 1]
    np.testing.assert_array_equal(image, data.data["img"])
    ends = data.meta["episode_ends"]
    lengths = np.diff(ends, prepend=0)
    np.testing.assert_array_equal(np.cumsum(np.bincount(loaded["episode_index"].ravel())), ends)
    np.testing.assert_array_equal(loaded["frame_index"].ravel(), np.concatenate([np.arange(n) for n in lengths]))
    np.testing.assert_allclose(loaded["timestamp"].ravel(), loaded["frame_index"].ravel() / 10, atol=1e-6)
    np.testing.assert_array_equal(loaded["goal"], np.repeat(data.meta["goal"], lengths, axis=0).astype(np.float32))
    done = np.isin(np.arange(ends[-1]), ends - 1)
    np.testing.assert_array_equal(loaded["next.done"].ravel(), done)
    np.testing.assert_array_equal(loaded["next.success"].ravel(), done & np.repeat(data.meta["success"], lengths))
    assert lerobot_dataset.fps == 10 and lerobot_dataset.meta.total_episodes == 2
    assert not (lerobot_dataset.root / "images").exists()  # the frames live in the parquet files only


def test_lerobot_writer_without_lerobot_says_why_and_how_to_install(monkeypatch, dataset, tmp_path):
    real_import = builtins.__import__

    def failing_import(name, *args, **kwargs):
        if name.startswith("lerobot"):
            raise RuntimeError("operator torchvision::nms does not exist")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", failing_import)
    with pytest.raises(ImportError, match="torchvision::nms") as info:
        write_lerobot(dataset, tmp_path / "lerobot")
    assert 'pip install -e ".[lerobot]"' in str(info.value) and "torchvision build" in str(info.value)
    assert not (tmp_path / "lerobot").exists()


@pytest.mark.parametrize("kwargs, match", [
    (dict(fps=0), "fps"),
    (dict(fps=2.5), "fps"),
    (dict(repo_id="demos"), "repo_id"),
    (dict(task=""), "task"),
])
def test_lerobot_writer_bad_arguments(kwargs, match, dataset, tmp_path):
    with pytest.raises(ValueError, match=match):
        write_lerobot(dataset, tmp_path / "lerobot", **kwargs)


def test_lerobot_writer_needs_a_new_root(dataset, tmp_path, cli_error):
    with pytest.raises(ValueError, match="exists"):
        write_lerobot(dataset, tmp_path)
    assert "exists" in cli_error(["export-lerobot", str(dataset), str(tmp_path)])  # through the command line


def test_a_folder_that_is_not_a_dataset_is_named(tmp_path, cli_error):
    (tmp_path / "notes.txt").write_text("not a replay buffer")
    error = cli_error(["train", "--algo", "diffusion", "--dataset", str(tmp_path), "--out", str(tmp_path / "run")])
    assert "is not a dataset" in error and "logpush demos" in error and str(tmp_path) in error
