"""Demonstrations in Diffusion Policy's push-T zarr layout: the layout of its human data,
the block keypoints as its keypoint manager places them, the units both ways, and the
replay check in gym-pusht."""
import csv

import numpy as np
import pytest

pytest.importorskip("gym_pusht")
pytestmark = pytest.mark.xdist_group("pusht_zarr")  # one worker records the module's episodes once

from agents.imitation.gym_demos import export_logpush, record_in_gym  # noqa: E402
from agents.imitation.pusht_zarr import (BLOCK_KEYPOINTS_PX, block_keypoints, episode_slices,  # noqa: E402
                                         read_pusht_zarr, replay_error, replay_in_gym)
from logpush_env.gym_pusht import _make_world  # noqa: E402

# pusht_cchi_v7_replay.zarr, Diffusion Policy's 206 human episodes: key -> (shape, dtype)
HUMAN_FILE = {"data/action": ((25650, 2), "float32"), "data/img": ((25650, 96, 96, 3), "float32"),
              "data/keypoint": ((25650, 9, 2), "float32"), "data/n_contacts": ((25650, 1), "float32"),
              "data/state": ((25650, 5), "float32"), "meta/episode_ends": ((206,), "int64")}
OPTIONS = dict(horizon=8, iterations=1, final_iterations=3, w_position=30, w_angle=30)  # as test_planner_expert's


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("gym")
    summary = record_in_gym(2, out, batch=2, first_seed=11, max_steps=20, planner_options=OPTIONS, progress=False,
                            failures=True)
    return summary, read_pusht_zarr(out / "pusht.zarr", images=True), out


def test_export_has_the_human_files_keys_shapes_and_dtypes(recorded):
    summary, data, _ = recorded
    steps, episodes = summary["steps_kept"], summary["kept"]
    assert sorted(data) == sorted(HUMAN_FILE) and episodes == 2
    for key, (shape, dtype) in HUMAN_FILE.items():
        expected = (episodes,) if key == "meta/episode_ends" else (steps,) + shape[1:]
        assert data[key].shape == expected and data[key].dtype == np.dtype(dtype), key
    assert data["meta/episode_ends"][-1] == steps
    assert 0 <= data["data/img"].min() and data["data/img"].max() <= 255 and data["data/img"].max() > 1  # 0-255, not 0-1


def test_recorded_episodes_are_gym_pushts_own_steps(recorded):
    """States, frames and keypoints are gym-pusht's before each action; replaying the stored
    targets from the first state gives the states back to float32 rounding (< 1e-3 px)."""
    _, data, _ = recorded
    for part in episode_slices(data["meta/episode_ends"]):
        states, actions = data["data/state"][part], data["data/action"][part]
        assert replay_error(states, replay_in_gym(states, actions)) < 1e-3
        np.testing.assert_allclose(data["data/keypoint"][part], block_keypoints(states), atol=1e-3)
    # absolute targets (px) near the agent, not displacements (the adapter leads the agent by a few px)
    lead = np.linalg.norm(data["data/action"] - data["data/state"][:, :2], axis=1)
    assert lead.max() < 100 and np.linalg.norm(data["data/action"], axis=1).min() > 100


def test_keypoints_follow_the_block_as_pymunk_moves_it():
    """The keypoint map, placed by a block pose, is pymunk's local_to_world of the same points,
    and every keypoint lies on the T as drawn (within its 2 px outline and 1 px shift)."""
    import shapely

    world = _make_world("state")
    world.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        world.block.angle = float(rng.uniform(-np.pi, np.pi))
        world.block.position = tuple(rng.uniform(150, 350, 2))
        state = np.array([*world.agent.position, *world.block.position, world.block.angle])
        ours = block_keypoints(state[None])[0]
        theirs = np.array([world.block.local_to_world(tuple(k)) for k in BLOCK_KEYPOINTS_PX])
        np.testing.assert_allclose(ours, theirs, atol=1e-9)
    tee = shapely.union(shapely.box(-60, 0, 60, 30), shapely.box(-15, 30, 15, 120))
    assert max(tee.distance(shapely.Point(k)) for k in BLOCK_KEYPOINTS_PX) <= 3.0
    world.close()


def test_logpush_demonstrations_convert_to_gym_pushts_units(tmp_path):
    """A LogPush teacher dataset exported: states are the frame map of LogPush's (px, the
    angle wrapped), and each target, sent to gym-pusht's PD agent from the stored position
    with the velocity carried from the targets before it, lands it where LogPush commanded."""
    from agents.imitation.datasets import read_zarr
    from agents.teaching.teacher import teacher_demos
    from logpush_env.gym_frame import points_to_gym, state_to_gym
    from logpush_env.gym_pusht import pd_substeps

    teacher_demos("models/pusht_gym_shac/seed_0", 2, tmp_path / "teacher", batch=2, images=False,
                  progress=False)
    logpush = read_zarr(tmp_path / "teacher" / "demos.zarr", images=False)
    summary = export_logpush(tmp_path / "teacher", tmp_path / "px", images=False, progress=False)
    data = read_pusht_zarr(tmp_path / "px" / "pusht.zarr")
    assert "data/img" not in data and summary["kept"] == logpush.n_episodes
    mapped = np.array([state_to_gym(q) for q in logpush.data["state"]])
    mapped[:, 4] %= 2 * np.pi
    np.testing.assert_allclose(data["data/state"], mapped, atol=1e-3)
    world = _make_world("state")
    for part in episode_slices(data["meta/episode_ends"]):
        velocity = np.zeros(2)
        for t in range(part.start, part.stop):
            x, velocity = pd_substeps(data["data/state"][t, :2].astype(float), velocity,
                                      data["data/action"][t].astype(float), world.k_p, world.k_v, world.dt, 10)
            np.testing.assert_allclose(x, points_to_gym(logpush.data["target"][t]), atol=2e-2)  # float32 px
    world.close()


def test_diffusion_policy_on_the_export_acts_in_plain_gym_pusht(recorded, tmp_path):
    """Trained on the export (one short epoch), the policy reads plain gym-pusht's own state
    observation and answers with absolute targets in its pixels; evaluated there, it reports
    LeRobot's two metrics."""
    import gymnasium as gym

    from agents.imitation.pusht_policy import PushTDiffusionPolicy, evaluate_plain, features, train_pusht_diffusion

    _, data, out = recorded
    run = train_pusht_diffusion(out, tmp_path / "dp", epochs=1, batch_size=16, progress=False)
    assert run["samples"] == len(data["data/action"]) and run["episodes"] == 2
    x = features(data["data/state"][:3])
    np.testing.assert_allclose(x[:, :18], data["data/keypoint"][:3].reshape(3, -1), atol=1e-3)
    np.testing.assert_allclose(x[:, 18:], data["data/state"][:3, :2])
    env = gym.make("gym_pusht/PushT-v0", obs_type="state")
    obs, _ = env.reset(seed=3)
    policy = PushTDiffusionPolicy.load(tmp_path / "dp")
    action = policy.act(obs)
    assert action.shape == (2,) and env.action_space.contains(np.clip(action, 0, 512).astype(np.float32))
    env.close()
    policy.reset()
    assert policy.act(np.stack([obs, obs, obs])).shape == (3, 2)  # a batch of episodes at once
    summary = evaluate_plain(tmp_path / "dp", episodes=3, first_seed=9, max_steps=5, out=tmp_path / "eval",
                             progress=False, batch=2)  # a full batch, then a partial one
    assert summary["episodes"] == 3 and 0 <= summary["pc_success"] <= 100 and 0 <= summary["avg_max_reward"] <= 1
    with open(tmp_path / "eval" / "episodes.csv") as f:
        assert [row["seed"] for row in csv.DictReader(f)] == ["9", "10", "11"]
    for bad in (dict(episodes=0), dict(first_seed=-5), dict(batch=0)):
        with pytest.raises(ValueError, match=f"{next(iter(bad))} must be an integer"):
            evaluate_plain(tmp_path / "dp", **{"episodes": 1, **bad}, progress=False)
