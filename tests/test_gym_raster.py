"""gym-pusht-style frames: a hand-built reference of the scene's pixels, gym-pusht's own
frames for the same mapped states, pygame's own primitives, and the pusher read back from them."""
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
    # (within 1 level: OpenCV rounds in fixed point)
    assert np.all(np.abs(image[10:86, 0].astype(int) - (255 * (1 - w) + COLORS["wall"][0] * w)) <= 1)
    assert tuple(image[48, 95]) != COLORS["background"]  # the wall at 506 px
    assert (image == np.array(COLORS["agent"], np.uint8)).all(-1).sum() > 0  # the disk's darker ring
    assert (image == np.array(COLORS["block_edge"], np.uint8)).all(-1).sum() > 20  # the T's edge bands


@pytest.fixture(scope="module")
def gym_pusht_frames():
    """gym-pusht's own 96 x 96 frames over 4 episodes of pushes at the T (contact in most of
    them), beside the mapped states and goals."""
    pytest.importorskip("gym_pusht")
    import gymnasium as gym

    world = gym.make("gym_pusht/PushT-v0", obs_type="pixels", render_mode="rgb_array").unwrapped
    rng, theirs, qs, goals, contacts = np.random.default_rng(0), [], [], [], 0
    for seed in range(4):
        obs, _ = world.reset(seed=seed)
        for _ in range(25):
            state = np.array([*world.agent.position, *world.block.position, world.block.angle])
            qs.append(frame.state_to_logpush(state))
            goals.append(frame.pose_to_logpush(world.goal_pose))
            theirs.append(obs)
            obs, _, _, _, info = world.step(np.array(world.block.position) + rng.normal(0.0, 10.0, 2))
            contacts += info["n_contacts"] > 0
    world.close()
    return np.array(theirs), np.array(qs), np.array(goals), contacts


def test_frames_equal_gym_pusht_frames_of_the_same_states(gym_pusht_frames):
    """Pixel for pixel, but for pymunk's collision marks (red segments at the contacts, not
    drawn here): every other pixel equals gym-pusht's, and those differ towards red."""
    theirs, qs, goals, contacts = gym_pusht_frames
    assert contacts > 50  # the pushes touch the T
    ours = render_gym_frames(PARAMS, qs, goals)
    assert np.array_equal(ours[0], theirs[0])  # a reset state: no contact
    differ = (ours != theirs).any(-1)
    red = np.array([231, 76, 60])
    towards_red = np.abs(theirs.astype(int) - red).sum(-1) < np.abs(ours.astype(int) - red).sum(-1)
    assert differ.mean() < 2e-3, differ.mean()
    assert (differ & ~towards_red).sum() <= 1, np.argwhere(differ & ~towards_red)


@pytest.fixture(scope="module")
def pygame_module():
    pygame = pytest.importorskip("pygame")
    return pygame


def drawn_by_pygame(pygame, draw, size=64) -> np.ndarray:
    surface = pygame.Surface((size, size))
    surface.fill((0, 0, 0))
    draw(surface)
    return np.array(pygame.surfarray.pixels3d(surface))[:, :, 0].T > 0  # (row, column)


def test_primitives_equal_pygame_s(pygame_module):
    """Filled polygons (rotated boxes), disks and 4 px lines, against pygame drawing them
    (the masks jitted once, as the rasterizer calls them: op by op they took 10 s)."""
    import jax

    from logpush_env import gym_raster

    polygon_mask, wide_line_mask = jax.jit(gym_raster.polygon_mask), jax.jit(gym_raster.wide_line_mask)
    disk_mask = gym_raster.disk_mask

    pygame, rng = pygame_module, np.random.default_rng(1)
    cols, rows = np.arange(64)[None, :], np.arange(64)[:, None]
    for _ in range(40):
        centre, angle, half = rng.uniform(20, 44, 2), rng.uniform(0, np.pi), rng.uniform(2, 15, 2)
        c, s = np.cos(angle), np.sin(angle)
        corners = [tuple(int(round(v)) for v in centre + np.array([[c, -s], [s, c]]) @ (sx * half[0], sy * half[1]))
                   for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        xs, ys = np.array(corners).T
        expected = drawn_by_pygame(pygame, lambda f: pygame.draw.polygon(f, (255, 255, 255), corners + corners[:1]))
        np.testing.assert_array_equal(np.asarray(polygon_mask(xs, ys, cols, rows)), expected, err_msg=str(corners))
        p1, p2 = (tuple(int(v) for v in rng.integers(5, 59, 2)) for _ in range(2))
        expected = drawn_by_pygame(pygame, lambda f: pygame.draw.lines(f, (255, 255, 255), False, [p1, p2], 4))
        np.testing.assert_array_equal(np.asarray(wide_line_mask(np.array(p1), np.array(p2), cols, rows)), expected,
                                      err_msg=str((p1, p2)))
    for radius in (2, 11, 15):
        x0, y0 = (int(v) for v in rng.integers(20, 44, 2))
        expected = drawn_by_pygame(pygame, lambda f: pygame.draw.circle(f, (255, 255, 255), (x0, y0), radius, 0))
        np.testing.assert_array_equal(np.asarray(disk_mask(x0, y0, radius, cols, rows)), expected)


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
