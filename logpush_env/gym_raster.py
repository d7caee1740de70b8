"""Frames in gym-pusht's style, drawn in JAX (pure, jit- and vmap-able): the observation
``gym_pixels`` of LogPush's envs, for pixel policies meant to act on gym-pusht's frames.

gym-pusht draws a 512 x 512 px screen with pygame and shrinks it to 96 x 96 with OpenCV's
bilinear ``resize``.  On the screen, from the back: white; the goal T filled light green;
the walls (light grey bands 4 px wide at 5 and 506 px); the agent (a royal-blue disk of
15 px with a lighter disk of 11 px); the T, box by box (bar, then stem), filled light slate
grey with a darker 4 px band along each box's edges (so a line crosses the T where the
stem meets the bar).  Here every screen pixel is a point sample of those shapes at its
integer position, and each 96 x 96 pixel blends the four screen pixels that OpenCV's
bilinear resize reads; only those screen pixels are drawn, and the moving shapes only in a
window around each (as ``raster`` draws LogPush's frames).  The scene is LogPush's state mapped by ``gym_frame``: gym-pusht's
screen shows LogPush's world turned by pi about the goal T's centroid, at 600 px per m.
"""
from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from .functional import block_pose
from .gym_frame import CENTRE_PX, SCALE
from .raster import _to_block_frame

SCREEN = 512  # gym-pusht's screen, px
WALLS = (5.0, 506.0)  # the wall segments' lines, px (both axes)
WALL_RADIUS = 2.0  # px
AGENT_INNER = 11.0  # the lighter inner disk's radius, px (the agent's less 4)
EDGE_RADIUS = 2.0  # half width of the T's edge bands, px
AGENT_RADIUS_BOUND = 40.0  # px: the agent's window holds any disk up to this radius
COLORS = dict(  # pygame's named colours, and pymunk_override's light_color (x 1.2, int) of the fills
    background=(255, 255, 255), goal=(144, 238, 144), wall=(211, 211, 211), agent=(65, 105, 225),
    agent_inner=(78, 126, 255), block_fill=(142, 163, 183), block_edge=(119, 136, 153))


def _taps(size: int):
    """OpenCV's bilinear taps for ``SCREEN`` -> ``size``: per output index, the two screen
    indices (size, 2) and their weights (size, 2)."""
    source = (np.arange(size) + 0.5) * SCREEN / size - 0.5
    low = np.floor(source)
    w = source - low
    index = np.clip(np.stack([low, low + 1], 1), 0, SCREEN - 1)
    return index, np.stack([1.0 - w, w], 1)


def _box_distance(lx, ly, box):
    """Signed distance (m, negative inside) of block-frame points to one box's boundary."""
    cx, cy, hx, hy = box
    dx, dy = jnp.abs(lx - cx) - hx, jnp.abs(ly - cy) - hy
    outside = jnp.sqrt(jnp.maximum(dx, 0.0) ** 2 + jnp.maximum(dy, 0.0) ** 2)
    return outside + jnp.minimum(jnp.maximum(dx, dy), 0.0)


def _screen_samples(size: int):
    """The screen columns (= rows) that the taps read, sorted (n,), and each output index's
    two taps as positions in that list (size, 2) with their weights (size, 2)."""
    index, weights = _taps(size)
    samples = np.unique(index)
    return samples, np.searchsorted(samples, index), weights


def _background(samples) -> np.ndarray:
    """White with the walls, at the sampled screen pixels (n, n, 3) float32."""
    u, v = samples[None, :], samples[:, None]
    image = np.broadcast_to(np.array(COLORS["background"], np.float32), (len(samples), len(samples), 3)).copy()
    inside = lambda w: (w >= WALLS[0] - WALL_RADIUS) & (w <= WALLS[1] + WALL_RADIUS)  # noqa: E731
    wall = np.zeros((len(samples), len(samples)), bool)
    for line in WALLS:
        wall |= ((np.abs(u - line) <= WALL_RADIUS) & inside(v)) | ((np.abs(v - line) <= WALL_RADIUS) & inside(u))
    image[wall] = COLORS["wall"]
    return image


def _window_length(samples, radius_px: float) -> int:
    """The most sampled screen pixels in any interval of 2 ``radius_px`` (a window's side)."""
    ends = np.searchsorted(samples, samples + 2.0 * radius_px, side="right")
    return int(min(len(samples), (ends - np.arange(len(samples))).max() + 1))


def _paint_window(image, samples, centre_px, radius_px: float, paint):
    """Apply ``paint(patch (L, L, 3), LogPush x (1, L), y (L, 1))`` to the sampled pixels of
    ``image`` within ``radius_px`` of the screen point ``centre_px``."""
    side = _window_length(samples, radius_px)
    grid = jnp.asarray(samples, jnp.float32)
    first = jnp.clip(jnp.searchsorted(grid, centre_px - radius_px), 0, len(samples) - side)  # (col, row)
    cols = jax.lax.dynamic_slice(grid, (first[0],), (side,))
    rows = jax.lax.dynamic_slice(grid, (first[1],), (side,))
    start = (first[1], first[0], jnp.zeros((), first.dtype))
    patch = jax.lax.dynamic_slice(image, start, (side, side, 3))
    x = (CENTRE_PX[0] - cols[None, :]) / SCALE  # LogPush coordinates of the window's screen pixels, m
    y = (CENTRE_PX[1] - rows[:, None]) / SCALE
    return jax.lax.dynamic_update_slice(image, paint(patch, x, y), start)


def _fill(image, mask, color):
    return jnp.where(mask[..., None], jnp.asarray(color, jnp.float32), image)


def gym_style_frame(boxes, pusher_radius, block, pusher, goal, size: int = 96) -> jax.Array:
    """The (size, size, 3) uint8 gym-pusht-style frame of the block ``boxes`` at pose ``block``
    (x, y, theta), the pusher at ``pusher`` (x, y) and the goal at pose ``goal``, all in
    LogPush's frame (m, rad).  Only the goal, the agent and the T are drawn, each in a window
    of the sampled screen pixels around it, over the constant background and walls."""
    samples, taps, tap_w = _screen_samples(size)
    px = 1.0 / SCALE
    block, goal, pusher = jnp.asarray(block), jnp.asarray(goal), jnp.asarray(pusher)
    image = jnp.asarray(_background(samples))
    reach = max(np.hypot(abs(cx) + hx, abs(cy) + hy) for cx, cy, hx, hy in boxes) * SCALE + EDGE_RADIUS + 2.0

    def to_screen(point):
        return jnp.asarray(CENTRE_PX, jnp.float32) - SCALE * point[:2]

    def goal_paint(patch, x, y):
        gx, gy = _to_block_frame(x, y, goal)
        return _fill(patch, jnp.any(jnp.stack([_box_distance(gx, gy, b) <= 0 for b in boxes]), 0), COLORS["goal"])

    def agent_paint(patch, x, y):
        r, radius = jnp.sqrt((x - pusher[0]) ** 2 + (y - pusher[1]) ** 2), jnp.round(pusher_radius * SCALE)
        patch = _fill(patch, r <= radius * px, COLORS["agent"])
        return _fill(patch, r <= (radius - 4.0) * px, COLORS["agent_inner"])

    def block_paint(patch, x, y):
        bx, by = _to_block_frame(x, y, block)
        for b in boxes:
            d = _box_distance(bx, by, b)
            patch = _fill(patch, d <= 0, COLORS["block_fill"])
            patch = _fill(patch, jnp.abs(d) <= EDGE_RADIUS * px, COLORS["block_edge"])
        return patch

    image = _paint_window(image, samples, to_screen(goal), reach, goal_paint)
    image = _paint_window(image, samples, to_screen(pusher), AGENT_RADIUS_BOUND, agent_paint)
    image = _paint_window(image, samples, to_screen(block), reach, block_paint)
    # bilinear resize: each output pixel blends its four taps
    gathered = image[jnp.asarray(taps)[:, None, :, None], jnp.asarray(taps)[None, :, None, :]]  # (size, size, 2, 2, 3)
    weights = jnp.asarray(tap_w, jnp.float32)[:, None, :, None] * jnp.asarray(tap_w, jnp.float32)[None, :, None, :]
    return jnp.round((gathered * weights[..., None]).sum((2, 3))).astype(jnp.uint8)


def gym_scene_frame(params, q, goal, size: int = 96) -> jax.Array:
    """The gym-pusht-style frame of configuration ``q`` (nq,) with ``goal`` for the model ``params``."""
    return gym_style_frame(params.boxes, params.pusher_radius, block_pose(params, q), q[:2], goal, size)


@lru_cache(maxsize=8)
def _batched(size: int):
    return jax.jit(jax.vmap(lambda params, q, goal: gym_scene_frame(params, q, goal, size), in_axes=(None, 0, 0)))


def render_gym_frames(params, qs, goal, size: int = 96) -> np.ndarray:
    """gym-pusht-style frames (T, size, size, 3) uint8 of configurations ``qs`` (T, nq) with
    ``goal`` (3,) or one goal per configuration (T, 3): numpy in and out."""
    qs = np.atleast_2d(np.asarray(qs, np.float64))
    if qs.ndim != 2 or qs.shape[1] != params.nq:
        raise ValueError(f"qs must have shape (T, {params.nq}), got shape {qs.shape}")
    goals = np.broadcast_to(np.asarray(goal, np.float64), (len(qs), 3))
    return np.array(_batched(int(size))(params, qs, goals))
