"""The learned keypoint reader: its keypoints are the T's vertices and area centroid (checked
with shapely), the rigid fit recovers a pose from them and degrades gently with noise, the net
keeps its keypoints on the frame, a short training stores a reader that loads and acts as its
policy on what it reads, bad settings are named, and the stored reader reads fresh scenes as
well as its run.json says."""
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from shapely import affinity
from shapely.geometry import Point, Polygon
from shapely.geometry import box as shapely_box
from shapely.ops import unary_union

from agents.imitation.student_policy import StudentAgent
from agents.perception.keypoint_reader import (CELLS, KeypointNet, KeypointReader, check_settings, fit_pose, keypoints,
                                    train_keypoint_reader)
from agents.models import load_agent
from agents.perception.pose_reader import POLICY_DIR, ReaderAgent, draw_scenes, reading_errors, sample_scenes
from logpush_env.params import preset

PARAMS = preset("pusht_gym")
STUDENT = "models/student_pusht_gym_shacselected_random_state"
STORED = Path("models/keypoints_pusht_gym_shacselected_gym_pixels")


def posed_t(q):
    parts = [shapely_box(cx - hw, cy - hh, cx + hw, cy + hh) for cx, cy, hw, hh in PARAMS.boxes]
    shape = affinity.rotate(unary_union(parts), q[4], origin=(0, 0), use_radians=True)
    return affinity.translate(shape, q[2], q[3])


def random_q(n, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-0.2, 0.2, (n, 4)), rng.uniform(-np.pi, np.pi, n)])


def test_keypoints_are_the_posed_ts_vertices_its_centroid_and_the_pusher():
    q = random_q(50, 0)
    points = keypoints(q)
    assert points.shape == (50, 10, 2)
    for row, found in zip(q, points):
        shape = posed_t(row)
        corners = np.array(shape.exterior.coords[:-1])
        assert len(corners) == 8
        for vertex in found[:8]:  # each a corner of the T, each corner once
            assert np.min(np.hypot(*(corners - vertex).T)) < 1e-12
        assert len({tuple(np.round(v, 9)) for v in found[:8]}) == 8
        assert Polygon(found[:8]).area == pytest.approx(shape.area, rel=1e-9)  # in outline order
        assert Point(found[8]).distance(shape.centroid) < 1e-12
        np.testing.assert_array_equal(found[9], row[:2])


def test_the_rigid_fit_recovers_the_pose_and_degrades_gently_with_noise():
    q = random_q(200, 1)
    exact = fit_pose(keypoints(q)[:, :9])
    np.testing.assert_allclose(exact[:, :2], q[:, 2:4], atol=1e-12)
    np.testing.assert_allclose(np.angle(np.exp(1j * (exact[:, 2] - q[:, 4]))), 0.0, atol=1e-12)
    noise = 0.002  # m on each keypoint coordinate
    noisy = keypoints(q)[:, :9] + np.random.default_rng(2).normal(0.0, noise, (200, 9, 2))
    fitted = fit_pose(noisy)
    assert np.sqrt(np.mean(np.sum((fitted[:, :2] - q[:, 2:4]) ** 2, axis=1))) < 2 * noise  # averaged over 9
    assert np.max(np.abs(np.angle(np.exp(1j * (fitted[:, 2] - q[:, 4]))))) < 0.1


def test_the_nets_keypoints_lie_on_the_frame():
    torch.manual_seed(0)
    logits, points = KeypointNet(8)(torch.rand(3, 3, 96, 96))
    assert logits.shape == (3, 10, 576) and points.shape == (3, 10, 2)
    low, high = CELLS.min(axis=0), CELLS.max(axis=0)
    assert np.all(points.detach().numpy() >= low - 1e-6) and np.all(points.detach().numpy() <= high + 1e-6)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("keypoints")
    summary = train_keypoint_reader(StudentAgent.load(STUDENT), STUDENT, out, progress=False, frames=64, updates=30,
                                    channels=8, val_frames=64, eval_tasks=0)  # one drawn shape, as the tests' scenes
    return out, summary


def test_a_short_training_stores_a_reader_that_acts_as_its_policy(short_run):
    out, summary = short_run
    assert summary["final_loss"] < np.log(576)  # below the uniform maps' cross-entropy
    assert summary["validation"]["n"] == 64 and summary["samples"] == 64
    assert (out / POLICY_DIR / "model.pt").is_file() and str(out) not in (out / "run.json").read_text()
    agent = load_agent(out)
    assert isinstance(agent, ReaderAgent) and agent.env_id == "logpush_env/PushTGym-v0"
    q = sample_scenes(PARAMS, 64, np.random.default_rng(5))
    frames = draw_scenes(PARAMS, q)
    states = KeypointReader.load(out).read_state(frames)
    assert states.shape == (64, 6) and states.dtype == np.float32
    np.testing.assert_allclose(np.hypot(states[:, 4], states[:, 5]), 1.0, atol=1e-6)
    np.testing.assert_array_equal(agent.act(frames), StudentAgent.load(STUDENT).act(states))


@pytest.mark.parametrize("settings, bad", [({"frames": 0}, "frames"), ({"lr": -1.0}, "lr"), ({"channels": 7}, "channels"),
                                           ({"updates": 2.5}, "updates"), ({"sigma": 1}, "sigma")])
def test_bad_settings_are_named(settings, bad):
    with pytest.raises(ValueError, match=bad):
        check_settings(**settings)


def test_command_line_without_state_policy_is_one_line(cli_error, tmp_path):
    assert "--state-policy" in cli_error(["train", "--algo", "keypoint_reader", "--out", str(tmp_path / "x")])


@pytest.mark.skipif(not STORED.is_dir(), reason="no stored keypoint reader")
def test_the_stored_reader_reads_fresh_scenes_as_its_run_says():
    """On scenes drawn with a seed its training never used, the stored reader's mean errors stay
    within the 95th percentiles its run.json records on its own validation scenes."""
    recorded = json.loads((STORED / "run.json").read_text())["validation"]
    q = sample_scenes(PARAMS, 64, np.random.default_rng(12345))
    errors = reading_errors(KeypointReader.load(STORED).read_state(draw_scenes(PARAMS, q)), q)
    assert errors["block_px_mean"] <= recorded["block_px_p95"]
    assert errors["angle_deg_mean"] <= recorded["angle_deg_p95"]
    assert errors["pusher_px_mean"] <= recorded["pusher_px_p95"]
