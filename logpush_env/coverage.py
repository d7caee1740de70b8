"""Block outline and goal coverage (area of goal ∩ block over area of goal), in JAX.

The block is a union of interior-disjoint boxes, so the intersection area of
two blocks is the sum over box pairs of the areas of two convex quadrilaterals'
intersections.  Each of those is found exactly and branch-free with Green's
theorem: the boundary of A ∩ B is (edges of A inside B) + (edges of B inside A),
each edge clipped by the other box's half-planes (Cyrus-Beck).
"""
from __future__ import annotations

import math
from functools import lru_cache, partial

import jax
import jax.numpy as jnp
import numpy as np

_EDGE_TOL = 1e-12 # m: A's edges are clipped to B grown by this, B's to A shrunk by it,
# so that an edge lying on the other box's boundary is counted exactly once.


def rotation(theta):
    """2x2 rotation matrix of angle ``theta`` (rad, counterclockwise)."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    return jnp.array([[c, -s], [s, c]])


def box_corners(boxes) -> np.ndarray:
    """Corners of each box in the block frame, counterclockwise: (n_boxes, 4, 2), m."""
    return np.array(
        [[(cx - hx, cy - hy), (cx + hx, cy - hy), (cx + hx, cy + hy), (cx - hx, cy + hy)] for cx, cy, hx, hy in boxes]
    )


@lru_cache(maxsize=None)
def outline(boxes) -> np.ndarray:
    """Vertices of the block's outline in the block frame, counterclockwise, no repeat: (n, 2), m.
    (8 vertices for the T, 4 for a box.)"""
    from shapely.geometry import box as shapely_box
    from shapely.geometry.polygon import orient
    from shapely.ops import unary_union

    union = unary_union([shapely_box(cx - hx, cy - hy, cx + hx, cy + hy) for cx, cy, hx, hy in boxes])
    union = orient(union.simplify(0.0), sign=1.0)
    return np.asarray(union.exterior.coords)[:-1]


def to_world(points, pose):
    """Points (..., 2) in the block frame to the world, pose = (x, y, theta)."""
    return points @ rotation(pose[2]).T + pose[:2]


def _frames(boxes, pose):
    """Centres (n, 2), unit axes u and v (2,) and half extents (n, 2) of a block's boxes in the world."""
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    u, v = jnp.stack([c, s]), jnp.stack([-s, c])
    local = jnp.asarray([(cx, cy) for cx, cy, _, _ in boxes])
    half = jnp.asarray([(hx, hy) for _, _, hx, hy in boxes])
    centres = pose[:2] + local[:, :1] * u + local[:, 1:] * v
    return centres, u, v, half


def _edges(centres, u, v, half):
    """Edges of each box, counterclockwise: start points and directions, (n, 4, 2)."""
    signs = jnp.asarray([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
    corners = centres[:, None, :] + (signs[None, :, :1] * half[:, None, :1]) * u + (
        signs[None, :, 1:] * half[:, None, 1:]
    ) * v
    return corners, jnp.roll(corners, -1, axis=1) - corners


def _inside_boundary(start, direction, centres, u, v, half, grow):
    """For each edge of A (m, 4, 2) and box of B (n,), the integral of 1/2 (x dy - y dx)
    along the part of the edge inside that box grown by ``grow`` (m): (m, n)."""
    p0 = start[:, None, :, :]  # (m, 1, 4, 2) against boxes (1, n, 1, 2)
    d = direction[:, None, :, :]
    rel = p0 - centres[None, :, None, :]
    t0, t1 = 0.0, 1.0
    for axis, h in ((u, half[None, :, None, 0]), (v, half[None, :, None, 1])):
        a = rel[..., 0] * axis[0] + rel[..., 1] * axis[1]
        b = d[..., 0] * axis[0] + d[..., 1] * axis[1]
        h = h + grow
        safe = jnp.where(b == 0, 1.0, b)
        lo, hi = (-h - a) / safe, (h - a) / safe
        parallel_out = (b == 0) & (jnp.abs(a) > h)
        t0 = jnp.where(b == 0, jnp.where(parallel_out, 1.0, t0), jnp.maximum(t0, jnp.minimum(lo, hi)))
        t1 = jnp.where(b == 0, jnp.where(parallel_out, 0.0, t1), jnp.minimum(t1, jnp.maximum(lo, hi)))
    cross = p0[..., 0] * d[..., 1] - p0[..., 1] * d[..., 0]
    return 0.5 * jnp.sum(jnp.maximum(t1 - t0, 0.0) * cross, axis=-1)


def coverage(boxes, block_pose, goal_pose):
    """Area of (goal block ∩ block) / area of goal block; poses (x, y, theta).

    Blocks whose bounding circles are apart cover nothing, and the exact area is
    skipped (``lax.cond``; under ``vmap`` both branches run).  Coordinates are
    taken relative to the goal's centre (Green's theorem is translation
    invariant), which keeps the cross products small."""
    reach = 2 * max(math.hypot(abs(cx) + hx, abs(cy) + hy) for cx, cy, hx, hy in boxes)
    apart = jnp.sum((block_pose[:2] - goal_pose[:2]) ** 2) > reach**2
    return jax.lax.cond(apart, lambda b, g: jnp.zeros((), b.dtype), partial(_exact_coverage, boxes), block_pose, goal_pose)


def _exact_coverage(boxes, block_pose, goal_pose):
    origin = jnp.concatenate([goal_pose[:2], jnp.zeros(1)])
    block = _frames(boxes, block_pose - origin)
    goal = _frames(boxes, goal_pose - origin)
    from_block = _inside_boundary(*_edges(*block), *goal, _EDGE_TOL)
    from_goal = _inside_boundary(*_edges(*goal), *block, -_EDGE_TOL)
    area = float(sum(4 * hx * hy for _, _, hx, hy in boxes))
    return jnp.clip((jnp.sum(from_block) + jnp.sum(from_goal)) / area, 0.0, 1.0)
