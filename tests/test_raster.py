"""The JAX rasterizer against geometry (shapely) and against the matplotlib renderer."""
import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from shapely.geometry import Point, Polygon, box

from logpush_env import preset
from logpush_env import raster as R
from logpush_env.functional import default_goal
from logpush_env.rendering import Renderer, block_polygon, block_pose
from logpush_env.style import BACKGROUND_COLOR, BLOCK_COLOR, PUSHER_COLOR, rgb


def random_states(params, n, rng, spread=0.45):
    """Configurations with the block anywhere, partly out of the frame included."""
    qs = rng.uniform(-spread, spread, (n, params.nq))
    if params.rotation:
        qs[:, 4] = rng.uniform(-np.pi, np.pi, n)
    return qs


@pytest.mark.parametrize("name", ["box", "pusht"])
def test_signed_distance_matches_shapely(name):
    params = preset(name)
    poly = Polygon(block_polygon(params.boxes, (0.0, 0.0, 0.0)))
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.2, 0.2, (400, 2))
    d, _ = R._block_distance(params.boxes, jnp.asarray(points[:, 0]), jnp.asarray(points[:, 1]))
    expected = [(-1 if poly.contains(Point(p)) else 1) * poly.exterior.distance(Point(p)) for p in points]
    np.testing.assert_allclose(np.asarray(d), expected, atol=1e-9)


@pytest.mark.parametrize("name", ["box", "pusht"])
def test_filled_area_matches_the_polygon_inside_the_frame(name):
    params = preset(name)
    cv = R.canvas(params, 96)
    x, y = R._pixel_centres(cv, jnp.zeros(2, jnp.int32), cv.size)
    frame = box(-params.workspace, -params.workspace, params.workspace, params.workspace)
    for pose in [(0.05, -0.1, 0.3), (0.38, 0.1, 2.0), (-0.1, -0.41, -1.2)]:  # the last two cross the border
        d, _ = R._block_distance(params.boxes, *R._to_block_frame(x, y, jnp.asarray(pose, jnp.float32)))
        drawn = float(jnp.sum(R._fill(d, cv.pixel))) * cv.pixel**2
        exact = Polygon(block_polygon(params.boxes, pose)).intersection(frame).area
        assert drawn == pytest.approx(exact, rel=0.01), pose


def test_frames_show_the_block_where_it_is():
    """Orientation and framing: the block-coloured pixels' centroid is the block's centroid."""
    params = preset("pusht")
    rng = np.random.default_rng(1)
    qs = random_states(params, 8, rng, spread=0.25)
    qs[:, :2] = 0.39  # pusher in a corner, away from the block
    frames = R.render_frames(params, qs, default_goal(params), size=192)
    px = 2 * params.workspace / 192
    colour = np.asarray(rgb(BLOCK_COLOR)) * 255
    for q, f in zip(qs, frames):
        rows, cols = np.nonzero(np.abs(f.astype(float) - colour).max(axis=-1) < 3)
        x, y = -params.workspace + (cols + 0.5) * px, params.workspace - (rows + 0.5) * px
        # the T's frame origin is its area centroid; the goal outline may hide a few pixels
        assert np.hypot(x.mean() - q[2], y.mean() - q[3]) < px, q


@pytest.mark.parametrize("name", ["box", "pusht_norot", "pusht"])
def test_frames_look_like_the_matplotlib_render(name):
    params = preset(name)
    rng = np.random.default_rng(2)
    qs = random_states(params, 4, rng)
    goal = np.asarray(default_goal(params))
    for size in (96, 256):
        frames = R.render_frames(params, qs, goal, size=size)
        renderer = Renderer(size)
        for q, frame in zip(qs, frames):
            reference = renderer.render(params, block_pose(params, q), q[:2], goal)
            diff = np.abs(frame.astype(float) - reference.astype(float))
            assert diff.mean() < 1.0, (size, q, diff.mean())  # of 255, per channel
            assert np.mean(diff.max(axis=-1) > 64) < 0.005, (size, q)  # few pixels differ visibly


def test_single_env_pixels_equal_the_batched_rasterizer_and_change_with_the_state():
    env = gym.make("logpush_env/PushT-v0", obs_type="pixels")
    obs, _ = env.reset(seed=4)
    params, q, goal = env.unwrapped.params, env.unwrapped.q, env.unwrapped.goal
    np.testing.assert_array_equal(obs, R.render_frames(params, q[None], goal)[0])
    moved, *_ = env.step(np.array([1.0, 1.0]))
    assert np.abs(moved.astype(int) - obs.astype(int)).max() > 100  # the pusher moved by 2 cm = 2.4 px


def test_rasterizer_is_jittable_vmappable_and_checks_its_input():
    params = preset("box")
    cv = R.canvas(params, 32)
    poses = jnp.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    frames = jax.jit(jax.vmap(lambda b: R.draw(cv, b, jnp.array([0.3, 0.3]), 0.025, jnp.zeros(3))))(poses)
    assert frames.shape == (2, 32, 32, 3) and frames.dtype == jnp.uint8
    assert not np.array_equal(frames[0], frames[1])
    with pytest.raises(ValueError, match="shape"):
        R.render_frames(params, np.zeros((3, 5)), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        R.render_frames(params, np.full((1, 4), np.nan), np.zeros(3))
    with pytest.raises(ValueError, match="frame size"):
        R.canvas(params, 4)


@pytest.mark.parametrize("name", ["box", "pusht"])
def test_block_mask_and_pusher_centre_agree_with_a_fine_matplotlib_render(name):
    """Our 96 px frame against matplotlib at 480 px averaged down to 96 px (one resolution;
    matplotlib's own 96 px frames snap axis-aligned edges to the pixel grid): the block's
    mask (pixels nearer the block colour than the background) overlaps with IoU >= 0.95,
    and the pusher-coloured pixels centre on the pusher within a pixel in both."""
    params = preset(name)
    rng = np.random.default_rng(5)
    qs = random_states(params, 12, rng, spread=0.3)
    far = np.array([5.0, 5.0, 0.0])  # the goal outline out of the picture
    background, block, pusher = (np.asarray(rgb(c)) * 255 for c in (BACKGROUND_COLOR, BLOCK_COLOR, PUSHER_COLOR))
    fine = Renderer(480)
    px = 2 * params.workspace / 96

    def block_mask(frame):
        return np.abs(frame - background).max(axis=-1) > 0.5 * np.abs(block - background).max()

    def pusher_centre(frame):
        rows, cols = np.nonzero(np.abs(frame - pusher).max(axis=-1) < 40)
        return np.array([-params.workspace + (cols.mean() + 0.5) * px, params.workspace - (rows.mean() + 0.5) * px])

    for q in qs:
        pushed_away = q.copy()
        pushed_away[:2] = 5.0
        ours = R.render_frames(params, pushed_away[None], far)[0].astype(float)
        theirs = fine.render(params, block_pose(params, q), pushed_away[:2], far).astype(float)
        theirs = theirs.reshape(96, 5, 96, 5, 3).mean(axis=(1, 3))
        a, b = block_mask(ours), block_mask(theirs)
        assert (a & b).sum() / (a | b).sum() >= 0.95, q
        if np.hypot(*(q[:2] - q[2:4])) > 0.2:  # the pusher clear of the block
            ours = R.render_frames(params, q[None], far)[0].astype(float)
            theirs = fine.render(params, block_pose(params, q), q[:2], far).astype(float)
            theirs = theirs.reshape(96, 5, 96, 5, 3).mean(axis=(1, 3))
            assert np.abs(pusher_centre(ours) - q[:2]).max() < px
            assert np.abs(pusher_centre(theirs) - q[:2]).max() < px
