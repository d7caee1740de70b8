"""Signed distance between the disk pusher and the block's boxes.

Scalar, branch-free code written against an ``ops`` namespace (``logpush_env.ops``)
so that JAX and CasADi trace the same function.  Conventions: block frame origin
at the block's area centroid, angles counterclockwise, normals point from the
block to the pusher, distances in metres and negative in penetration.
"""
from __future__ import annotations

import math
from typing import List, NamedTuple, Optional, Tuple

_EPS = 1e-300  # keeps sqrt differentiable where the pusher sits exactly on a box
_BLOCKED = -1e3  # depth given to a face that must not be used as an exit (m)

# Faces of a box, in its local frame: (outward normal x, normal y).
FACES = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))


class Contact(NamedTuple):
    """One disk-box pair: gap ``phi`` (m), unit normal ``n`` (world, block to pusher),
    and ``r``, the witness point on the block relative to the block centre (world, m)."""

    phi: object
    nx: object
    ny: object
    rx: object
    ry: object


def inner_faces(boxes) -> Tuple[Tuple[Optional[Tuple[float, float]], ...], ...]:
    """For each box and face (order of ``FACES``), the interval of that face (in the
    face's tangent coordinate, box frame) shared with another box, i.e. interior to
    the block, or ``None``.  The T's stem top and the bar's bottom above the stem are such faces."""
    result = []
    for i, (cx, cy, hx, hy) in enumerate(boxes):
        faces = []
        for nx, ny in FACES:
            interval = None
            for j, (dx, dy, gx, gy) in enumerate(boxes):
                if i == j:
                    continue
                if nx != 0:  # vertical face at x = cx + nx*hx; does box j start there?
                    touches = abs((cx + nx * hx) - (dx - nx * gx)) < 1e-12
                    lo, hi = max(cy - hy, dy - gy) - cy, min(cy + hy, dy + gy) - cy
                else:
                    touches = abs((cy + ny * hy) - (dy - ny * gy)) < 1e-12
                    lo, hi = max(cx - hx, dx - gx) - cx, min(cx + hx, dx + gx) - cx
                if touches and hi > lo:
                    interval = (lo, hi)
            faces.append(interval)
        result.append(tuple(faces))
    return tuple(result)


def softplus(ops, a, length):
    """length * log(1 + exp(a / length)): a smooth max(a, 0), exact to within
    length * exp(-|a| / length); written so that it never overflows."""
    return ops.maximum(a, 0.0) + length * ops.log(1.0 + ops.exp(-ops.abs(a) / length))


def disk_box(ops, px, py, bx, by, cos_t, sin_t, box, radius, blocked=(None,) * 4, smoothing=0.0) -> Contact:
    """Contact between a disk (centre ``px, py``, ``radius``) and one box of a block
    at ``(bx, by)`` turned by the angle whose cosine and sine are given.

    Outside the box the distance is the usual box distance; with the disk centre
    inside, the exit is the nearest face that is not (widened by ``radius``)
    interior to the block, given by ``blocked`` (see ``inner_faces``).

    ``smoothing`` > 0 (a length, m) replaces the outside distance
    |max(e, 0)| by the infinitely differentiable |softplus(e)|, which rounds the
    corners on that scale; at contact (distance = radius >> smoothing) it differs
    from the exact distance by about smoothing^2 / radius.  The normal is then
    the distance's gradient (length slightly below one near the box).
    """
    cx, cy, hx, hy = box
    dx, dy = px - bx, py - by
    lx = cos_t * dx + sin_t * dy - cx  # disk centre in the box frame
    ly = -sin_t * dx + cos_t * dy - cy
    ex, ey = ops.abs(lx) - hx, ops.abs(ly) - hy

    inside = ops.maximum(ex, ey) <= 0
    sx = ops.where(lx >= 0, 1.0, -1.0)
    sy = ops.where(ly >= 0, 1.0, -1.0)
    # the outside branch is evaluated inside too (then discarded): a safe square root there
    # keeps its derivatives, which multiply zero, finite
    if smoothing:
        ox, oy = softplus(ops, ex, smoothing), softplus(ops, ey, smoothing)
        d_out = ops.sqrt(ops.where(inside, 1.0, ox * ox + oy * oy))
        slope_x = 0.5 * (1.0 + ops.tanh(ex / (2.0 * smoothing)))  # d softplus / d e, overflow-free
        slope_y = 0.5 * (1.0 + ops.tanh(ey / (2.0 * smoothing)))
        n_out_x, n_out_y = sx * ox * slope_x / d_out, sy * oy * slope_y / d_out
    else:
        ox, oy = ops.maximum(ex, 0.0), ops.maximum(ey, 0.0)
        d_out = ops.sqrt(ops.where(inside, 1.0, ox * ox + oy * oy + _EPS))
        n_out_x, n_out_y = sx * ox / d_out, sy * oy / d_out

    depths = (lx - hx, -lx - hx, ly - hy, -ly - hy)
    d_in, n_in_x, n_in_y = None, None, None
    for (fnx, fny), depth, interval in zip(FACES, depths, blocked):
        if interval is not None:
            t = ly if fnx != 0 else lx
            covered = (t > interval[0] - radius) * (t < interval[1] + radius)
            depth = ops.where(covered > 0, _BLOCKED, depth)
        if d_in is None:
            d_in, n_in_x, n_in_y = depth, fnx, fny
        else:
            better = depth > d_in
            d_in = ops.where(better, depth, d_in)
            n_in_x = ops.where(better, fnx, n_in_x)
            n_in_y = ops.where(better, fny, n_in_y)

    dist = ops.where(inside, d_in, d_out)
    nlx = ops.where(inside, n_in_x, n_out_x)
    nly = ops.where(inside, n_in_y, n_out_y)
    # witness point on the block, block frame, then rotated into the world (any point on
    # the line through the disk centre along n gives the same torque arm r x n)
    scale = dist / ops.sqrt(nlx * nlx + nly * nly)
    wx, wy = lx + cx - scale * nlx, ly + cy - scale * nly
    return Contact(
        phi=dist - radius,
        nx=cos_t * nlx - sin_t * nly,
        ny=sin_t * nlx + cos_t * nly,
        rx=cos_t * wx - sin_t * wy,
        ry=sin_t * wx + cos_t * wy,
    )


def block_contacts(ops, params, q) -> List[Contact]:
    """All disk-box contacts of configuration ``q`` (a sequence of scalars), one per box."""
    if params.rotation:
        cos_t, sin_t = ops.cos(q[4]), ops.sin(q[4])
    else:
        cos_t, sin_t = math.cos(params.fixed_angle), math.sin(params.fixed_angle)
    faces = inner_faces(params.boxes)
    return [
        disk_box(ops, q[0], q[1], q[2], q[3], cos_t, sin_t, box, params.pusher_radius, blocked, params.smoothing)
        for box, blocked in zip(params.boxes, faces)
    ]
