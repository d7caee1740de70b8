"""The scene as an RGB frame, drawn in JAX from signed distances (pure, jit- and vmap-able).

Same picture as the matplotlib renderer (``rendering``; colours and line widths from
``style``): the square image shows the workspace [-w, w]^2, row 0 at y = +w and column
0 at x = -w; on the background, the goal's dashed outline, the block (filled, black
edge) and the pusher (filled, black edge).  Force arrows are matplotlib's only.

Anti-aliasing: a pixel of width ``px`` sees the signed distance ``d`` (m) of a
shape's boundary across the interval [d - px/2, d + px/2]; its coverage is the
share of that interval inside the shape (fills) or inside the line's width
(outlines).  Only what moves is drawn: the goal, the block and the pusher each in
a fixed-size window of pixels around them (``lax.dynamic_slice`` /
``dynamic_update_slice``), on a constant background; the frame itself stays uint8.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from .coverage import outline
from .functional import block_pose
from .style import (
    BACKGROUND_COLOR,
    BLOCK_COLOR,
    EDGE_COLOR,
    EDGE_WIDTH,
    FRAME_INCHES,
    GOAL_COLOR,
    GOAL_DASHES,
    GOAL_WIDTH,
    PUSHER_COLOR,
    WORLD_COLOR,
    rgb,
)

PIXELS = 96  # observation frames are PIXELS x PIXELS (gym-pusht's size)
FRAME_BUCKET = 64  # render_frames pads its batch to a multiple of this


class Canvas(NamedTuple):
    """What fixes a frame's layout (hashable, static under jit): image size (pixels),
    workspace half width (m), the block's boxes, a bound on the pusher radius (m)
    that sizes the pusher's window, and the fixed world (walls, disks, polygons as on
    ``ModelParams``), drawn once into the background."""

    size: int
    workspace: float
    boxes: Tuple[Tuple[float, float, float, float], ...]
    pusher_bound: float
    world: tuple = ((), (), ())

    @property
    def pixel(self) -> float:
        """Pixel width, m."""
        return 2.0 * self.workspace / self.size

    @property
    def point(self) -> float:
        """One typographic point (line widths), m."""
        return 2.0 * self.workspace / (72.0 * FRAME_INCHES)

    def window(self, radius: float) -> int:
        """Side (pixels) of a window that holds a shape within ``radius`` m of its centre."""
        return min(self.size, int(math.ceil(2.0 * radius / self.pixel)) + 3)


def canvas(params, size: int = PIXELS) -> Canvas:
    """The canvas of a model's scene at ``size`` x ``size`` pixels."""
    if not isinstance(size, (int, np.integer)) or isinstance(size, bool) or size < 8:
        raise ValueError(f"frame size must be an integer >= 8 pixels, got {size!r}")
    return Canvas(int(size), float(params.workspace), tuple(params.boxes), float(params.pusher_radius),
                  (tuple(params.walls), tuple(params.disks), tuple(params.polygons)))


@lru_cache(maxsize=16)
def background(cv: Canvas) -> np.ndarray:
    """The constant part of a frame (size, size, 3) uint8: the background colour and, drawn as
    matplotlib does, each wall's blocked side (filled), each disk and polygon (filled, black
    edge); the polygons' distance outside is that of the farthest edge line (exact but at
    the vertices)."""
    image = np.broadcast_to(np.asarray(rgb(BACKGROUND_COLOR)), (cv.size, cv.size, 3))
    walls, disks, polygons = cv.world
    if not (walls or disks or polygons):
        return np.round(255.0 * image).astype(np.uint8)
    px, half_width = cv.pixel, 0.5 * EDGE_WIDTH * cv.point
    centres = (np.arange(cv.size) + 0.5) * px
    x, y = (-cv.workspace + centres)[None, :], (cv.workspace - centres)[:, None]

    def over(image, color, d, line=False):  # _fill's and _line's coverage, in numpy (a constant)
        alpha = (np.clip(np.minimum(d + 0.5 * px, half_width) - np.maximum(d - 0.5 * px, -half_width), 0.0, None) / px
                 if line else np.clip(0.5 - d / px, 0.0, 1.0))
        return image + alpha[..., None] * (np.asarray(rgb(color)) - image)

    for nx, ny, d in walls:
        image = over(image, WORLD_COLOR, nx * x + ny * y - d)
    shapes = [np.hypot(x - cx, y - cy) - a for cx, cy, a in disks]
    for vertices in polygons:
        v = np.asarray(vertices)
        edge = np.roll(v, -1, axis=0) - v
        normal = np.stack([edge[:, 1], -edge[:, 0]], 1) / np.linalg.norm(edge, axis=1)[:, None]
        shapes.append(np.max([nx * (x - vx) + ny * (y - vy) for (nx, ny), (vx, vy) in zip(normal, v)], axis=0))
    for d in shapes:
        image = over(over(image, WORLD_COLOR, d), EDGE_COLOR, d, line=True)
    return np.round(255.0 * np.asarray(image)).astype(np.uint8)


@lru_cache(maxsize=None)
def _outline_segments(boxes):
    """The block outline's segments in the block frame, each axis-aligned (the boxes are):
    (horizontal, fixed coordinate, start and end of the varying one, arc length at the
    start), m, in order around the outline."""
    start = outline(boxes)
    end = np.roll(start, -1, axis=0)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(end - start, axis=1))[:-1]])
    segments = []
    for a, b, s0 in zip(start, end, arc):
        horizontal = bool(abs(a[1] - b[1]) < 1e-12)
        if not horizontal and abs(a[0] - b[0]) > 1e-12:
            raise ValueError(f"the block outline has a slanted edge {a} -> {b}; the boxes must be axis-aligned")
        k = 0 if horizontal else 1  # the varying coordinate
        segments.append((horizontal, float(a[1 - k]), float(a[k]), float(b[k]), float(s0)))
    return tuple(segments)


def _reach(boxes) -> float:
    """Largest distance from the block origin to a point of the block, m."""
    return max(math.hypot(abs(cx) + hx, abs(cy) + hy) for cx, cy, hx, hy in boxes)


def _block_distance(boxes, lx, ly):
    """Signed distance (m, negative inside) of points (lx, ly), block frame (arrays of one
    shape), to the block's outline, and the outline's arc length (m) at the nearest point."""
    best, arc = None, None
    for horizontal, fixed, a, b, s0 in _outline_segments(boxes):
        along, across = (lx, ly) if horizontal else (ly, lx)
        foot = jnp.clip(along, min(a, b), max(a, b))
        dist2 = (along - foot) ** 2 + (across - fixed) ** 2
        s = s0 + jnp.abs(foot - a)
        if best is None:
            best, arc = dist2, s
        else:
            closer = dist2 < best
            best, arc = jnp.where(closer, dist2, best), jnp.where(closer, s, arc)
    inside = None
    for cx, cy, hx, hy in boxes:
        in_box = (jnp.abs(lx - cx) <= hx) & (jnp.abs(ly - cy) <= hy)
        inside = in_box if inside is None else inside | in_box
    d = jnp.sqrt(best)
    return jnp.where(inside, -d, d), arc


def _fill(d, px):
    """Coverage of a pixel of width ``px`` by the inside (d <= 0) of a shape."""
    return jnp.clip(0.5 - d / px, 0.0, 1.0)


def _line(d, half_width, px):
    """Coverage of a pixel of width ``px`` by a line of ``half_width`` along d = 0."""
    return jnp.clip(jnp.minimum(d + 0.5 * px, half_width) - jnp.maximum(d - 0.5 * px, -half_width), 0.0, None) / px


def _dashes(s, dash, gap, px):
    """Coverage of a pixel by the dashes of a dashed line at arc length ``s`` (m)."""
    phase = jnp.mod(s, dash + gap)
    signed = jnp.where(phase < dash, jnp.minimum(phase, dash - phase), -jnp.minimum(phase - dash, dash + gap - phase))
    return jnp.clip(0.5 + signed / px, 0.0, 1.0)


def _over(image, color, alpha):
    return image + alpha[..., None] * (jnp.asarray(color, image.dtype) - image)


def _pixel_centres(cv: Canvas, corner, side: int):
    """World x (1, side) and y (side, 1) of the window's pixel centres, corner = (row, col)."""
    idx = jnp.arange(side, dtype=jnp.float32) + 0.5
    x = -cv.workspace + (corner[1] + idx) * cv.pixel
    y = cv.workspace - (corner[0] + idx) * cv.pixel
    return x[None, :], y[:, None]


def _window_corner(cv: Canvas, centre, radius: float, side: int):
    """Top-left (row, col) of a ``side`` window around ``centre`` (m), kept inside the image."""
    col = jnp.floor((centre[0] - radius + cv.workspace) / cv.pixel)
    row = jnp.floor((cv.workspace - centre[1] - radius) / cv.pixel)
    return jnp.clip(jnp.stack([row, col]), 0, cv.size - side).astype(jnp.int32)


def _paint(image, cv: Canvas, centre, radius: float, paint):
    """Apply ``paint(pixels (s, s, 3), world x (1, s), world y (s, 1))`` to the window of ``image``
    around ``centre`` that holds everything within ``radius`` m of it."""
    side = cv.window(radius)
    corner = _window_corner(cv, centre, radius, side)
    start = (corner[0], corner[1], jnp.zeros((), jnp.int32))
    patch = jax.lax.dynamic_slice(image, start, (side, side, 3)).astype(jnp.float32) / 255.0
    patch = paint(patch, *_pixel_centres(cv, corner, side))
    return jax.lax.dynamic_update_slice(image, jnp.round(255.0 * patch).astype(jnp.uint8), start)


def _to_block_frame(x, y, pose):
    """World points (x, y) in the frame of a block at ``pose`` (x, y, theta)."""
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    dx, dy = x - pose[0], y - pose[1]
    return c * dx + s * dy, c * dy - s * dx


def draw(cv: Canvas, block, pusher, pusher_radius, goal) -> jax.Array:
    """The frame (size, size, 3) uint8 of the block at pose ``block`` (x, y, theta), the
    pusher disk at ``pusher`` (x, y) of ``pusher_radius`` (m, at most ``cv.pusher_bound``)
    and the goal outline at pose ``goal``."""
    px, pt = cv.pixel, cv.point
    block, goal = jnp.asarray(block, jnp.float32), jnp.asarray(goal, jnp.float32)
    pusher, pusher_radius = jnp.asarray(pusher, jnp.float32), jnp.asarray(pusher_radius, jnp.float32)
    image = jnp.asarray(background(cv))
    reach = _reach(cv.boxes)
    dash, gap = (GOAL_WIDTH * f * pt for f in GOAL_DASHES)

    def goal_paint(patch, x, y):
        d, s = _block_distance(cv.boxes, *_to_block_frame(x, y, goal))
        return _over(patch, rgb(GOAL_COLOR), _line(d, 0.5 * GOAL_WIDTH * pt, px) * _dashes(s, dash, gap, px))

    def block_paint(patch, x, y):
        d, _ = _block_distance(cv.boxes, *_to_block_frame(x, y, block))
        patch = _over(patch, rgb(BLOCK_COLOR), _fill(d, px))
        return _over(patch, rgb(EDGE_COLOR), _line(d, 0.5 * EDGE_WIDTH * pt, px))

    def pusher_paint(patch, x, y):
        d = jnp.sqrt((x - pusher[0]) ** 2 + (y - pusher[1]) ** 2) - pusher_radius
        patch = _over(patch, rgb(PUSHER_COLOR), _fill(d, px))
        return _over(patch, rgb(EDGE_COLOR), _line(d, 0.5 * EDGE_WIDTH * pt, px))

    margin = GOAL_WIDTH * pt + px
    image = _paint(image, cv, goal[:2], reach + margin, goal_paint)
    image = _paint(image, cv, block[:2], reach + margin, block_paint)
    image = _paint(image, cv, pusher, cv.pusher_bound + margin, pusher_paint)
    return image


def scene_frame(cv: Canvas, params, q, goal) -> jax.Array:
    """The frame of configuration ``q`` (nq,) with ``goal`` (x, y, theta) for the model ``params``."""
    return draw(cv, block_pose(params, q), q[:2], params.pusher_radius, goal)


@lru_cache(maxsize=16)
def _batched(cv: Canvas):
    return jax.jit(jax.vmap(lambda params, q, goal: scene_frame(cv, params, q, goal), in_axes=(None, 0, 0)))


def render_frames(params, qs, goal, size: int = PIXELS) -> np.ndarray:
    """Frames (T, size, size, 3) uint8 of configurations ``qs`` (T, nq) with ``goal``
    (x, y, theta) or one goal per configuration (T, 3): numpy in and out."""
    qs = np.atleast_2d(np.asarray(qs, np.float64))
    if qs.ndim != 2 or qs.shape[1] != params.nq:
        raise ValueError(f"qs must have shape (T, {params.nq}), got shape {qs.shape}")
    goals = np.broadcast_to(np.asarray(goal, np.float64), (len(qs), 3))
    if not (np.all(np.isfinite(qs)) and np.all(np.isfinite(goals))):
        raise ValueError("qs and goal must be finite")
    n = len(qs)
    padded = -(-n // FRAME_BUCKET) * FRAME_BUCKET  # one compile per bucket of lengths, not per length
    qs = np.concatenate([qs, np.repeat(qs[-1:], padded - n, 0)])
    goals = np.concatenate([goals, np.repeat(goals[-1:], padded - n, 0)])
    return np.asarray(_batched(canvas(params, size))(params, qs, goals))[:n]
