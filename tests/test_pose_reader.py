"""The pose reader: its scenes never overlap the block (checked with shapely), it reads the
pose and the pusher off gym-pusht-style frames where they are drawn, it is blind to a turn
of the frame's colours it does not know, and the reader and its state policy act as one."""
import subprocess
import sys

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import Point
from shapely.geometry import box as shapely_box
from shapely.ops import unary_union

from agents.perception.pose_reader import (POLICY_DIR, ReaderAgent, assemble_reader, block_shares, check_settings, read_block,
                                read_pusher, read_state, reading_errors, pusher_gaps, sample_scenes)
from agents.imitation.student_policy import StudentAgent
from logpush_env.gym_frame import SCALE, points_to_gym, points_to_logpush
from logpush_env.gym_raster import COLORS, render_gym_frames
from logpush_env.params import GOAL_ANGLE, preset

PARAMS = preset("pusht_gym")
STUDENT = "models/student_pusht_gym_shacselected_random_state"
GOAL = np.array([0.0, 0.0, GOAL_ANGLE])


def block_polygon(q):
    """The block of configuration ``q`` (5,) as a shapely polygon (m)."""
    parts = [shapely_box(cx - hw, cy - hh, cx + hw, cy + hh) for cx, cy, hw, hh in PARAMS.boxes]
    shape = affinity.rotate(unary_union(parts), q[4], origin=(0, 0), use_radians=True)
    return affinity.translate(shape, q[2], q[3])


@pytest.fixture(scope="module")
def scenes():
    q = sample_scenes(PARAMS, 64, np.random.default_rng(3))
    return q, render_gym_frames(PARAMS, q, GOAL)


def test_gaps_equal_shapelys_distance_outside_and_are_negative_inside():
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(-0.2, 0.2, (400, 4)), rng.uniform(-np.pi, np.pi, 400)])
    gaps = pusher_gaps(PARAMS, q)
    for row, gap in zip(q, gaps):
        shape, centre = block_polygon(row), Point(row[0], row[1])
        if shape.contains(centre):
            assert gap < -PARAMS.pusher_radius
        else:
            assert gap + PARAMS.pusher_radius == pytest.approx(shape.distance(centre), abs=1e-12)


def test_scenes_never_overlap_the_block_and_keep_their_shares():
    q = sample_scenes(PARAMS, 2000, np.random.default_rng(1), near_goal=0.5, touch=0.5)
    clearance = np.array([block_polygon(row).distance(Point(row[0], row[1])) for row in q]) - PARAMS.pusher_radius
    assert clearance.min() > 0 and np.all(np.abs(q[:, :2]) <= PARAMS.pusher_bound)
    assert 0.4 < np.mean(clearance < 0.02) < 0.7  # the touching half, and a few of the others
    assert 0.45 < np.mean(np.hypot(q[:, 2], q[:, 3]) < 0.1) < 0.75
    far = sample_scenes(PARAMS, 500, np.random.default_rng(2), near_goal=0.0, touch=0.0)
    assert np.hypot(far[:, 2], far[:, 3]).max() > 0.25  # uniform over 25 cm along each axis


def test_the_block_is_read_where_it_is_drawn(scenes):
    q, frames = scenes
    errors = reading_errors(read_state(frames), q)
    # screen px and degrees: a frame pixel is 5.3 screen px wide, and a degree turns the bar's ends by 1 px
    assert errors["block_px_mean"] < 1.5 and errors["block_px_max"] < 5
    assert errors["angle_deg_mean"] < 1.5 and errors["angle_deg_max"] < 8


def test_the_shares_add_up_to_the_blocks_area(scenes):
    """Each frame's block shares add up to the T's area in frame pixels, within its drawn
    outline (fat edges 2 px either side of the polygon's boundary)."""
    q, frames = scenes
    inside = np.all(np.abs(points_to_gym(q[:, 2:4]) - 256) < 150, axis=1)  # clear of the walls
    total = block_shares(frames[inside]).sum(axis=(1, 2))
    area = sum(4 * hw * hh for _, _, hw, hh in PARAMS.boxes) * (SCALE * 96 / 512) ** 2  # frame pixels
    outline = 480 * 2 * (96 / 512) ** 2  # the T's perimeter (480 px) times the edges' outer 2 px
    assert np.all(total > area) and np.all(total < area + 2 * outline)


def test_a_turned_frame_reads_as_the_turned_pose():
    """Turning the frame by a half turn about its centre (the frame's own symmetry) turns the
    block read about the screen's centre by pi: the reading is a function of the pixels."""
    q = sample_scenes(PARAMS, 16, np.random.default_rng(5), near_goal=0.0)
    frames = render_gym_frames(PARAMS, q, GOAL)
    turned = np.ascontiguousarray(frames[:, ::-1, ::-1])
    read, again = read_block(frames), read_block(turned)
    centre = points_to_logpush(np.array([[256.0, 256.0]]))[0]  # the screen's centre in LogPush's frame
    np.testing.assert_allclose(again[:, :2], 2 * centre - read[:, :2], atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (again[:, 2] - read[:, 2] - np.pi))), 0.0, atol=1e-9)


def test_the_pusher_is_read_where_it_is_drawn(scenes):
    q, frames = scenes
    read = read_pusher(frames)
    clear = np.all((points_to_gym(q[:, :2]) > 25) & (points_to_gym(q[:, :2]) < 487), axis=1)  # walls drawn over it
    error = np.hypot(*(read - q[:, :2]).T)[clear] * SCALE
    assert clear.sum() > 30 and np.median(error) < 1.0 and error.max() < 2.0  # screen px


def test_a_frame_without_the_block_reads_no_pose_and_holds_the_pusher_still(scenes):
    _, frames = scenes
    blank = np.full((1, 96, 96, 3), COLORS["background"], np.uint8)
    assert block_shares(blank).sum() == 0 and np.all(np.isnan(read_block(blank)[:, :2]))
    agent = ReaderAgent(StudentAgent.load(STUDENT))
    actions = agent.act(np.concatenate([frames[:2], blank]))
    np.testing.assert_array_equal(actions[2], [0.0, 0.0])
    np.testing.assert_allclose(actions[:2], agent.act(frames[:2]), atol=1e-6)


def test_reader_agent_acts_as_its_policy_on_the_poses_read(scenes):
    _, frames = scenes
    agent = ReaderAgent(StudentAgent.load(STUDENT))
    states = read_state(frames)
    assert states.shape == (64, 6) and states.dtype == np.float32
    np.testing.assert_array_equal(agent.act(frames), StudentAgent.load(STUDENT).act(states))
    single = agent.act(frames[0])
    assert single.shape == (2,) and np.array_equal(single, agent.act(frames[:1])[0])


def test_an_assembled_reader_loads_and_names_its_policy(tmp_path):
    summary = assemble_reader(StudentAgent.load(STUDENT), STUDENT, tmp_path, progress=False, val_frames=64, eval_tasks=0)
    assert summary["state_policy"] == "student_pusht_gym_shacselected_random_state"
    assert summary["validation"]["n"] == 64 and (tmp_path / POLICY_DIR / "model.pt").is_file()
    from agents.models import load_agent

    agent = load_agent(tmp_path)
    assert isinstance(agent, ReaderAgent) and agent.env_id == "logpush_env/PushTGym-v0"


@pytest.mark.parametrize("shape", [(96, 96), (2, 96, 96), (1, 48, 48, 3), (1, 96, 96, 4)])
def test_frames_of_a_wrong_shape_are_named(shape):
    agent = ReaderAgent(StudentAgent.load(STUDENT))
    with pytest.raises(ValueError, match=r"frames must have shape \(N, 96, 96, 3\).*got shape"):
        agent.act(np.zeros(shape, np.uint8))


@pytest.mark.parametrize("settings, bad", [({"val_frames": 0}, "val_frames"), ({"eval_tasks": 1.5}, "eval_tasks"),
                                           ({"colour": 1}, "colour")])
def test_bad_settings_are_named(settings, bad):
    with pytest.raises(ValueError, match=bad):
        check_settings(**settings)


def test_a_state_policy_on_frames_is_refused(tmp_path):
    with pytest.raises(ValueError, match="state-policy"):
        pixels = "models/student_pusht_gym_shacbest_gym_pixels"
        assemble_reader(StudentAgent.load(pixels), pixels, tmp_path, progress=False, eval_tasks=0)


def test_command_line_without_state_policy_is_one_line():
    done = subprocess.run([sys.executable, "-m", "logpush_env.cli", "train", "--algo", "pose_reader", "--out", "x"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("logpush train: error: --state-policy")


def test_gym_pushts_own_frames_are_read_where_its_state_is():
    """Along an episode of the reader's own pushes in gym-pusht (pymunk's frames, with their
    collision marks), each frame reads within a few px and degrees of gym-pusht's state."""
    pytest.importorskip("gym_pusht")
    from logpush_env.gym_pusht import GymPushTEnv

    agent = ReaderAgent(StudentAgent.load(STUDENT))
    env = GymPushTEnv(obs_type="gym_pixels", model="pusht_gym", rho=agent.rho)
    frame, _ = env.reset(seed=0)
    read, true = [], []
    for _ in range(60):
        read.append(read_state(frame[None])[0])
        true.append(env.q.copy())
        frame, _, terminated, _, _ = env.step(agent.act(frame))
        if terminated:
            break
    env.close()
    errors = reading_errors(np.array(read), np.array(true))
    assert errors["block_px_mean"] < 1.5 and errors["block_px_max"] < 5
    assert errors["angle_deg_mean"] < 1.5 and errors["angle_deg_max"] < 8
