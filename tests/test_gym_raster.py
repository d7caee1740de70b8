"""gym-pusht-style frames: a hand-built reference of the scene's pixels, gym-pusht's own
frames for the same mapped states, and the pusher read back from them."""
import numpy as np
import pytest
import torch

from logpush_env import gym_frame as frame
from logpush_env.gym_raster import COLORS, render_gym_frames
from logpush_env.params import preset

PARAMS = preset("pusht")
GOAL = frame.pose_to_logpush(frame.GOAL_PX)


def pixel_of(point_px) -> tuple:
    """The 96 x 96 (row, column) whose centre is nearest the screen point (px)."""
    return int(point_px[1] * 96 / 512), int(point_px[0] * 96 / 512)


def test_frame_matches_a_hand_built_reference():
    """Every shape's colour where only that shape is, built by hand from gym-pusht's scene:
    the T at (150, 150) px, upright, the agent at (400, 400) px, the goal at (256, 256, pi / 4)."""
    block_px = np.array([150.0, 150.0, 0.0])
    agent_px = np.array([400.0, 400.0])
    q = np.concatenate([frame.points_to_logpush(agent_px), frame.pose_to_logpush(block_px)])
    image = render_gym_frames(PARAMS, q[None], GOAL)[0]
    assert image.shape == (96, 96, 3) and image.dtype == np.uint8
    expected = {  # screen point (px) -> colour; gym-pusht's T: bar y in [0, 30], stem y in [30, 120], x in [-15, 15]
        (60.0, 60.0): "background", (400.0, 100.0): "background",
        tuple(frame.GOAL_PX[:2] + frame._rot(frame.GOAL_PX[2]) @ [0.0, 80.0]): "goal",  # the goal's stem
        (400.0, 400.0): "agent_inner",
        (150.0 - 40.0, 150.0 + 15.0): "block_fill", (150.0, 150.0 + 80.0): "block_fill",
    }
    for point, name in expected.items():
        row, col = pixel_of(point)
        assert tuple(image[row, col]) == COLORS[name], (point, name, image[row, col])
    # column 0 blends screen columns 2 (white) and 3 (the wall band's first, 5 - 2 px) as OpenCV's bilinear resize
    w = (0.5 * 512 / 96 - 0.5) % 1.0
    assert np.all(image[10:86, 0] == round(255 * (1 - w) + COLORS["wall"][0] * w))
    assert tuple(image[48, 95]) != COLORS["background"]  # the wall at 506 px
    assert (image == np.array(COLORS["agent"], np.uint8)).all(-1).sum() > 0  # the disk's darker ring
    assert (image == np.array(COLORS["block_edge"], np.uint8)).all(-1).sum() > 20  # the T's edge bands


def test_frames_match_gym_pusht_frames_of_the_same_states():
    """gym-pusht's own 96 x 96 observation of 12 reset states against ours of the mapped
    states: mean absolute difference under 1 of 255 (measured 0.28)."""
    pytest.importorskip("gym_pusht")
    import gymnasium as gym

    world = gym.make("gym_pusht/PushT-v0", obs_type="pixels", render_mode="rgb_array").unwrapped
    theirs, qs = [], []
    for seed in range(12):
        obs, _ = world.reset(seed=seed)
        state = np.array([*world.agent.position, *world.block.position, world.block.angle])
        qs.append(frame.state_to_logpush(state))
        theirs.append(obs)
    ours = render_gym_frames(PARAMS, np.array(qs), frame.pose_to_logpush(world.goal_pose))
    difference = np.abs(ours.astype(float) - np.array(theirs, float)).mean((1, 2, 3))
    assert difference.max() < 1.0, difference


def test_pusher_is_read_back_from_gym_style_frames():
    from agents.rl.pixel_encoder import pusher_from_frames

    rng = np.random.default_rng(0)
    agent_px = rng.uniform(60.0, 450.0, (8, 2))
    qs = np.array([np.concatenate([frame.points_to_logpush(a), frame.pose_to_logpush([256.0, 150.0, 0.3])])
                   for a in agent_px])
    qs[:, 2:4] += 10.0  # the T far out of the screen: only the disk, the goal and the walls remain
    read = pusher_from_frames(torch.from_numpy(render_gym_frames(PARAMS, qs, GOAL)), 1.0, "gym_pixels").numpy()
    image = (agent_px / 512.0) * 2.0 - 1.0  # image coordinates: x right, y up
    np.testing.assert_allclose(read, np.column_stack([image[:, 0], -image[:, 1]]), atol=0.01)
