"""Frames in gym-pusht's style, drawn in JAX (pure, jit- and vmap-able): the observation
``gym_pixels`` of LogPush's envs, for pixel policies meant to act on gym-pusht's frames.

gym-pusht draws a 512 x 512 px screen with pygame and shrinks it to 96 x 96 with OpenCV's
bilinear ``resize``.  This module draws the same screen pixels by pygame's own rules and
resizes them in OpenCV's fixed point, so a frame equals gym-pusht's pixel for pixel.  On the
screen, in pygame's order: white; the goal T, box by box, a filled polygon of light green;
then pymunk's debug draw: the T, box by box (a filled polygon of light slate grey, then each
edge as a "fat segment": a line 4 px wide, a quadrilateral either side and a disk of 2 px at
each end, in the darker slate grey), the agent (a royal-blue disk of 15 px with a lighter
disk of 11 px) and, last, the walls (fat segments of light grey).  Every vertex and centre is
first rounded to whole pixels (half to even, as Python's ``round``).  The pixel rules,
checked against pygame 2.6 in the tests:

- a filled polygon: each row y between the lowest and highest vertex is filled between the
  pairs of its sorted edge crossings, x = x1 + floor((y - y1) (x2 - x1) / (y2 - y1)) for
  every edge with y1 <= y < y2 (and y2 = y on the last row), both ends included;
- a filled disk of radius r about (x0, y0): the midpoint circle's rows, x0 - w .. x0 + w - 1;
- a line of width 4 from p1 to p2: the Bresenham line (k-th step along the longer axis, the
  other moved by floor((2 k d_short + d_long - 1) / (2 d_long))), each of its pixels
  widened across that axis from -1 to +2.

Only the screen pixels that the resize reads are drawn, and the moving shapes only in a
window around each.  The scene is LogPush's state mapped by ``gym_frame``: gym-pusht's
screen shows LogPush's world turned by pi about the goal T's centroid, at 600 px per m.
Left out: pymunk's collision points (antialiased red segments 4 px long at each contact).
"""
from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from .functional import block_pose
from .gym_frame import CENTRE_PX, SCALE

SCREEN = 512  # gym-pusht's screen, px
WALL_SEGMENTS = (((5, 506), (5, 5)), ((5, 5), (506, 5)), ((506, 5), (506, 506)), ((5, 506), (506, 506)))  # px
AGENT_RING = 4  # px: the inner disk's radius is the agent's less this
SEGMENT_RADIUS = 2  # px: pymunk's fat segments (the walls' radius, and gym-pusht's T edges)
MAX_DISK = 40  # px: the largest disk drawn (the agent)
COLORS = dict(  # pygame's named colours, and pymunk_override's light_color of the fills (x 1.2, rounded by as_int)
    background=(255, 255, 255), goal=(144, 238, 144), wall=(211, 211, 211), agent=(65, 105, 225),
    agent_inner=(78, 126, 255), block_fill=(143, 163, 184), block_edge=(119, 136, 153))


def _taps(size: int):
    """OpenCV's bilinear taps for ``SCREEN`` -> ``size``: per output index, the two screen
    indices (size, 2) and their weights (size, 2)."""
    source = (np.arange(size) + 0.5) * SCREEN / size - 0.5
    low = np.floor(source)
    w = source - low
    index = np.clip(np.stack([low, low + 1], 1), 0, SCREEN - 1)
    return index, np.stack([1.0 - w, w], 1)


def _screen_samples(size: int):
    """The screen columns (= rows) that the taps read, sorted (n,), and each output index's
    two taps as positions in that list (size, 2) with their weights (size, 2)."""
    index, weights = _taps(size)
    samples = np.unique(index)
    return samples, np.searchsorted(samples, index), weights


def polygon_mask(xs, ys, cols, rows, xp=jnp):
    """pygame's filled polygon with integer vertices ``xs``, ``ys`` (V,) at the screen pixels
    ``cols`` (1, L) x ``rows`` (L, 1): (L, L) bool (``xp``: jax.numpy, or numpy for constants)."""
    x1, y1 = xs, ys
    x2, y2 = xp.roll(xs, -1), xp.roll(ys, -1)
    low_first = y1 < y2
    ya, yb = xp.where(low_first, y1, y2), xp.where(low_first, y2, y1)  # each edge's ends, lower y first
    xa, xb = xp.where(low_first, x1, x2), xp.where(low_first, x2, x1)
    miny, maxy = ys.min(), ys.max()
    y = rows[..., None]  # (L, 1, 1) against the edges (V,)
    crosses = (ya != yb) & (((y >= ya) & (y < yb)) | ((y == maxy) & (yb == maxy)))
    x = xa + xp.floor_divide((y - ya) * (xb - xa), xp.where(ya == yb, 1, yb - ya))
    big = xp.iinfo(xp.int32).max
    x = xp.sort(xp.where(crosses, x, big), axis=-1)  # (L, 1, V)
    c = cols[..., None]
    mask = xp.zeros(xp.broadcast_shapes(rows.shape, cols.shape), bool)
    for i in range(0, xs.shape[0] - 1, 2):
        mask |= (x[..., i] < big) & (x[..., i + 1] < big) & (c[..., 0] >= x[..., i]) & (c[..., 0] <= x[..., i + 1])
    flat = (ya == yb) & (ya > miny) & (ya < maxy)  # horizontal edges inside the rows: drawn as lines
    mask |= xp.any(flat & (y == ya) & (c >= xp.minimum(xa, xb)) & (c <= xp.maximum(xa, xb)), axis=-1)
    one_row = (miny == maxy) & (rows == miny) & (cols >= xs.min()) & (cols <= xs.max())
    return mask | one_row


@lru_cache(maxsize=1)
def _disk_widths() -> np.ndarray:
    """pygame's filled disks of radius 0..MAX_DISK by rows: (MAX_DISK + 1, 2 MAX_DISK + 1) int32,
    [radius, dy + MAX_DISK] -> w, the row dy from the centre pixel spans dx = -w .. w - 1 (its
    midpoint-circle spans' union; w = 0: empty)."""
    widths = np.zeros((MAX_DISK + 1, 2 * MAX_DISK + 1), np.int32)
    for r in range(1, MAX_DISK + 1):
        row = widths[r]

        def span(w, dy):
            row[dy + MAX_DISK] = max(row[dy + MAX_DISK], w)

        f, ddf_x, ddf_y, x, y = 1 - r, 0, -2 * r, 0, r
        while x < y:
            if f >= 0:
                y, ddf_y = y - 1, ddf_y + 2
                f += ddf_y
            x, ddf_x = x + 1, ddf_x + 2
            f += ddf_x + 1
            if f >= 0:
                span(x, y - 1)
                span(x, -y)
            span(y, x - 1)
            span(y, -x)
    return widths


def disk_mask(x0, y0, radius, cols, rows, xp=jnp):
    """pygame's filled disk of integer ``radius`` (<= MAX_DISK) about the pixel (x0, y0)."""
    dx, dy = cols - x0, rows - y0
    w = xp.asarray(_disk_widths())[xp.clip(radius, 0, MAX_DISK), xp.clip(dy + MAX_DISK, 0, 2 * MAX_DISK)]
    return (xp.abs(dy) <= MAX_DISK) & (dx >= -w) & (dx < w)


def wide_line_mask(p1, p2, cols, rows, xp=jnp):
    """pygame's line 4 px wide between the integer points ``p1``, ``p2`` (2,)."""
    (x1, y1), (x2, y2) = p1, p2
    dx, dy = xp.abs(x2 - x1), xp.abs(y2 - y1)
    sx, sy = xp.where(x2 >= x1, 1, -1), xp.where(y2 >= y1, 1, -1)
    steep = dx <= dy
    long_, short = xp.where(steep, dy, dx), xp.where(steep, dx, dy)
    k = xp.where(steep, (rows - y1) * sy, (cols - x1) * sx)  # steps along the longer axis
    moved = xp.floor_divide(2 * k * short + long_ - 1, xp.maximum(2 * long_, 1))
    on = (k >= 0) & (k <= long_)
    across_x = x1 + sx * moved  # the line's column in each row (steep)
    across_y = y1 + sy * moved  # its row in each column (not steep)
    wide_x = (cols >= across_x - 1) & (cols <= across_x + 2)
    wide_y = (rows >= across_y - 1) & (rows <= across_y + 2)
    return on & xp.where(steep, wide_x, wide_y)


def fat_segment_mask(p1, p2, cols, rows, xp=jnp):
    """pymunk's debug-draw fat segment of radius 2 between the integer points ``p1``, ``p2``:
    the wide line, and unless the ends coincide the quadrilateral p +- (|dy|, |dx|) (scaled to
    the radius, each rounded) and a disk of the radius at each end."""
    p1, p2 = xp.asarray(p1), xp.asarray(p2)
    mask = wide_line_mask(p1, p2, cols, rows, xp)
    ortho = xp.abs(xp.array([p2[1] - p1[1], p2[0] - p1[0]]))
    length = xp.sqrt(xp.sum(ortho.astype(xp.float32) ** 2))
    ortho = xp.round(ortho * (SEGMENT_RADIUS / xp.maximum(length, 1e-9))).astype(p1.dtype)
    quad = xp.stack([p1 - ortho, p1 + ortho, p2 + ortho, p2 - ortho])
    ends = (polygon_mask(quad[:, 0], quad[:, 1], cols, rows, xp)
            | disk_mask(p1[0], p1[1], SEGMENT_RADIUS, cols, rows, xp) | disk_mask(p2[0], p2[1], SEGMENT_RADIUS, cols, rows, xp))
    return mask | (ends & (length > 0))


def _fill(image, mask, color):
    return jnp.where(mask[..., None], jnp.asarray(color, jnp.int32), image)


@lru_cache(maxsize=4)
def _walls(size: int) -> np.ndarray:
    """Where the walls are, at the sampled screen pixels (n, n) bool."""
    samples = _screen_samples(size)[0].astype(np.int32)
    cols, rows = samples[None, :], samples[:, None]
    return np.any([fat_segment_mask(np.array(a), np.array(b), cols, rows, np) for a, b in WALL_SEGMENTS], axis=0)


@lru_cache(maxsize=16)
def _world(size: int, world) -> np.ndarray:
    """Where LogPush's fixed world (walls, disks, polygons as on ``ModelParams``, m) is, at the
    sampled screen pixels (n, n) bool, by pygame's rules on whole screen pixels: each
    wall's blocked side and each polygon a filled polygon, each disk a filled disk (radius
    at most ``MAX_DISK`` px)."""
    samples = _screen_samples(size)[0].astype(np.int32)
    cols, rows = samples[None, :], samples[:, None]
    mask = np.zeros((len(samples), len(samples)), bool)
    walls, disks, polygons = world
    far = 2.0  # m: a wall's blocked side as a square this far out, beyond the screen
    shapes = []
    for nx, ny, d in walls:
        n, t = np.array([nx, ny]), np.array([-ny, nx])
        shapes.append([d * n + far * t, d * n - far * t, d * n - far * t - far * n, d * n + far * t - far * n])
    shapes += [np.asarray(vertices) for vertices in polygons]
    for vertices in shapes:
        screen = np.round(np.asarray(CENTRE_PX) - SCALE * np.asarray(vertices)).astype(np.int32)
        mask |= polygon_mask(screen[:, 0], screen[:, 1], cols, rows, np)
    for x, y, a in disks:
        radius = int(round(a * SCALE))
        if radius > MAX_DISK:
            raise ValueError(f"gym-style frames draw disks of at most {MAX_DISK / SCALE} m radius, got disk {(x, y, a)}")
        centre = np.round(np.asarray(CENTRE_PX) - SCALE * np.array([x, y])).astype(np.int32)
        mask |= disk_mask(centre[0], centre[1], radius, cols, rows, np)
    return mask


def _window_length(samples, radius_px: float) -> int:
    """The most sampled screen pixels in any interval of 2 ``radius_px`` (a window's side)."""
    ends = np.searchsorted(samples, samples + 2.0 * radius_px, side="right")
    return int(min(len(samples), (ends - np.arange(len(samples))).max() + 1))


def _paint_window(image, samples, centre_px, radius_px: float, paint):
    """Apply ``paint(patch (L, L, 3), columns (1, L), rows (L, 1))`` (integer screen pixels) to
    the sampled pixels of ``image`` within ``radius_px`` of the screen point ``centre_px``."""
    side = _window_length(samples, radius_px)
    grid = jnp.asarray(samples, jnp.int32)
    first = jnp.clip(jnp.searchsorted(grid, centre_px - radius_px), 0, len(samples) - side)  # (col, row)
    cols = jax.lax.dynamic_slice(grid, (first[0],), (side,))
    rows = jax.lax.dynamic_slice(grid, (first[1],), (side,))
    start = (first[1], first[0], jnp.zeros((), first.dtype))
    patch = jax.lax.dynamic_slice(image, start, (side, side, 3))
    return jax.lax.dynamic_update_slice(image, paint(patch, cols[None, :], rows[:, None]), start)


def _to_screen(points) -> jax.Array:
    """LogPush points (..., 2+), m (their first two coordinates) on gym-pusht's screen, px (float)."""
    return jnp.asarray(CENTRE_PX, jnp.float32) - SCALE * points[..., :2]


def _box_corners(box, pose) -> jax.Array:
    """A box (cx, cy, hx, hy) of the block frame at ``pose`` (x, y, theta, m): its corners on
    gym-pusht's screen (4, 2) px, in pymunk's order, rounded to whole pixels."""
    cx, cy, hx, hy = box
    local = jnp.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    world = pose[:2] + local @ jnp.array([[c, s], [-s, c]])
    return jnp.round(_to_screen(world)).astype(jnp.int32)


def gym_style_frame(boxes, pusher_radius, block, pusher, goal, size: int = 96, world=((), (), ())) -> jax.Array:
    """The (size, size, 3) uint8 gym-pusht-style frame of the block ``boxes`` at pose ``block``
    (x, y, theta), the pusher of radius ``pusher_radius`` at ``pusher`` (x, y) and the goal at
    pose ``goal``, all in LogPush's frame (m, rad).  Only the goal, the agent and the T are
    drawn, each in a window of the sampled screen pixels around it, over white and under
    the walls; ``world`` (walls, disks, polygons as on ``ModelParams``) is drawn last with
    gym-pusht's walls, in their colour, as pymunk draws static shapes."""
    samples, taps, tap_w = _screen_samples(size)
    block, goal, pusher = jnp.asarray(block), jnp.asarray(goal), jnp.asarray(pusher)
    n = len(samples)
    image = jnp.broadcast_to(jnp.asarray(COLORS["background"], jnp.int32), (n, n, 3))
    reach = max(np.hypot(abs(cx) + hx, abs(cy) + hy) for cx, cy, hx, hy in boxes) * SCALE + 2 * SEGMENT_RADIUS + 2.0

    def box_corners(pose):  # (B, 4, 2)
        return jnp.stack([_box_corners(b, pose) for b in boxes])

    def fills(corners, cols, rows):  # (B, L, L): each box's filled polygon
        return jax.vmap(polygon_mask, (0, 0, None, None))(corners[..., 0], corners[..., 1], cols, rows)

    def goal_paint(patch, cols, rows):
        return _fill(patch, fills(box_corners(goal), cols, rows).any(0), COLORS["goal"])

    def agent_paint(patch, cols, rows):
        centre = jnp.round(_to_screen(pusher)).astype(jnp.int32)
        radius = jnp.round(pusher_radius * SCALE).astype(jnp.int32)
        patch = _fill(patch, disk_mask(centre[0], centre[1], radius, cols, rows), COLORS["agent"])
        return _fill(patch, disk_mask(centre[0], centre[1], radius - AGENT_RING, cols, rows), COLORS["agent_inner"])

    def block_paint(patch, cols, rows):
        corners = box_corners(block)
        ends = jnp.roll(corners, -1, axis=1)  # each edge from corner i to corner i + 1
        edges = jax.vmap(fat_segment_mask, (0, 0, None, None))(corners.reshape(-1, 2), ends.reshape(-1, 2), cols, rows)
        edges = edges.reshape(len(boxes), 4, *edges.shape[1:]).any(1)
        for fill, edge in zip(fills(corners, cols, rows), edges):  # box by box: its fill, then its edges
            patch = _fill(_fill(patch, fill, COLORS["block_fill"]), edge, COLORS["block_edge"])
        return patch

    image = _paint_window(image, samples, _to_screen(goal), reach, goal_paint)
    image = _paint_window(image, samples, _to_screen(block), reach, block_paint)
    image = _paint_window(image, samples, _to_screen(pusher), MAX_DISK, agent_paint)
    static = _walls(size) | _world(size, world) if any(world) else _walls(size)
    image = _fill(image, jnp.asarray(static), COLORS["wall"])  # pymunk draws the static shapes last
    return _resize(image, taps, tap_w)


def _resize(image, taps, tap_w) -> jax.Array:
    """OpenCV's bilinear resize of the sampled screen (n, n, 3) int32 to (size, size, 3) uint8,
    in its fixed point: weights in 1/2048, the rows' sums shifted right by 4 before the column
    pass, each product's top 16 bits kept, then (sum + 2) >> 2 (as its vectorised 8-bit path)."""
    weights = jnp.asarray(np.round(tap_w * 2048).astype(np.int32))  # (size, 2)
    taps = jnp.asarray(taps)
    rows = image[:, taps[:, 0]] * weights[None, :, 0, None] + image[:, taps[:, 1]] * weights[None, :, 1, None]
    rows = rows >> 4  # (n, size, 3)
    out = ((rows[taps[:, 0]] * weights[:, 0, None, None]) >> 16) + ((rows[taps[:, 1]] * weights[:, 1, None, None]) >> 16)
    return ((out + 2) >> 2).astype(jnp.uint8)


def gym_scene_frame(params, q, goal, size: int = 96) -> jax.Array:
    """The gym-pusht-style frame of configuration ``q`` (nq,) with ``goal`` for the model ``params``."""
    world = (tuple(params.walls), tuple(params.disks), tuple(params.polygons))
    return gym_style_frame(params.boxes, params.pusher_radius, block_pose(params, q), q[:2], goal, size, world)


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
