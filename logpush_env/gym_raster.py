"""Frames in gym-pusht's style, drawn in JAX (pure, jit- and vmap-able): the observation
``gym_pixels`` of LogPush's envs, for pixel policies meant to act on gym-pusht's frames.

gym-pusht draws a 512 x 512 px screen with pygame and shrinks it to 96 x 96 with OpenCV's
bilinear ``resize``.  On the screen, from the back: white; the goal T filled light green;
the walls (light grey bands 4 px wide at 5 and 506 px); the agent (a royal-blue disk of
15 px with a lighter disk of 11 px); the T, box by box (bar, then stem), filled light slate
grey with a darker 4 px band along each box's edges (so a line crosses the T where the
stem meets the bar).  Here every screen pixel is a point sample of those shapes at its
integer position, and each 96 x 96 pixel blends the four screen pixels that OpenCV's
bilinear resize reads.  The scene is LogPush's state mapped by ``gym_frame``: gym-pusht's
screen shows LogPush's world turned by pi about the goal T's centroid, at 600 px per m.
"""
from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from .functional import block_pose
from .gym_frame import CENTRE_PX, SCALE

SCREEN = 512  # gym-pusht's screen, px
WALLS = (5.0, 506.0)  # the wall segments' lines, px (both axes)
WALL_RADIUS = 2.0  # px
AGENT_INNER = 11.0  # the lighter inner disk's radius, px (the agent's less 4)
EDGE_RADIUS = 2.0  # half width of the T's edge bands, px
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


def _in_frame(x, y, pose):
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    dx, dy = x - pose[0], y - pose[1]
    return c * dx + s * dy, c * dy - s * dx


def gym_style_frame(boxes, pusher_radius, block, pusher, goal, size: int = 96) -> jax.Array:
    """The (size, size, 3) uint8 gym-pusht-style frame of the block ``boxes`` at pose ``block``
    (x, y, theta), the pusher at ``pusher`` (x, y) and the goal at pose ``goal``, all in
    LogPush's frame (m, rad)."""
    rows, row_w = _taps(size)
    cols, col_w = _taps(size)
    u = jnp.asarray(np.unique(cols))  # screen columns and rows that the taps read
    v = jnp.asarray(np.unique(rows))
    x = (CENTRE_PX[0] - u[None, :]) / SCALE  # LogPush coordinates of those screen pixels, m
    y = (CENTRE_PX[1] - v[:, None]) / SCALE
    x, y = jnp.broadcast_to(x, (len(v), len(u))), jnp.broadcast_to(y, (len(v), len(u)))
    px = 1.0 / SCALE
    image = jnp.broadcast_to(jnp.asarray(COLORS["background"], jnp.float32), x.shape + (3,))

    def paint(image, mask, color):
        return jnp.where(mask[..., None], jnp.asarray(color, jnp.float32), image)

    gx, gy = _in_frame(x, y, jnp.asarray(goal))
    image = paint(image, jnp.any(jnp.stack([_box_distance(gx, gy, b) <= 0 for b in boxes]), 0), COLORS["goal"])
    su, sv = jnp.broadcast_to(u[None, :], x.shape), jnp.broadcast_to(v[:, None], x.shape)
    wall = jnp.zeros(x.shape, bool)
    for line in WALLS:
        wall |= (jnp.abs(su - line) <= WALL_RADIUS) & (sv >= WALLS[0] - WALL_RADIUS) & (sv <= WALLS[1] + WALL_RADIUS)
        wall |= (jnp.abs(sv - line) <= WALL_RADIUS) & (su >= WALLS[0] - WALL_RADIUS) & (su <= WALLS[1] + WALL_RADIUS)
    image = paint(image, wall, COLORS["wall"])
    r = jnp.sqrt((x - pusher[0]) ** 2 + (y - pusher[1]) ** 2)
    radius_px = jnp.round(pusher_radius * SCALE)
    image = paint(image, r <= radius_px * px, COLORS["agent"])
    image = paint(image, r <= (radius_px - 4.0) * px, COLORS["agent_inner"])
    bx, by = _in_frame(x, y, jnp.asarray(block))
    for b in boxes:
        d = _box_distance(bx, by, b)
        image = paint(image, d <= 0, COLORS["block_fill"])
        image = paint(image, jnp.abs(d) <= EDGE_RADIUS * px, COLORS["block_edge"])
    # bilinear resize: gather the taps from the sampled rows and columns
    row_at = jnp.asarray(np.searchsorted(np.unique(rows), rows))  # (size, 2) into v
    col_at = jnp.asarray(np.searchsorted(np.unique(cols), cols))  # (size, 2) into u
    taps = image[row_at[:, None, :, None], col_at[None, :, None, :]]  # (size, size, 2, 2, 3)
    weights = jnp.asarray(row_w, jnp.float32)[:, None, :, None] * jnp.asarray(col_w, jnp.float32)[None, :, None, :]
    return jnp.round((taps * weights[..., None]).sum((2, 3))).astype(jnp.uint8)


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
