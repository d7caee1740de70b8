"""Signed distances of the contact pairs: the disk pusher against the block's boxes, and
the world's fixed geometry (half-plane walls, disk and convex polygon obstacles) against
block and pusher.

Scalar, branch-free code written against an ``ops`` namespace (``logpush_env.ops``)
so that JAX and CasADi trace the same function.  Conventions: block frame origin
at the block's area centroid, angles counterclockwise, normals point from the
block to the other body (from an obstacle to the pusher for that pair), distances
in metres and negative in penetration.
"""
from __future__ import annotations

import math
from functools import lru_cache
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


def block_angle(ops, params, q):
    """Cosine and sine of the block's angle in configuration ``q``."""
    if params.rotation:
        return ops.cos(q[4]), ops.sin(q[4])
    return math.cos(params.fixed_angle), math.sin(params.fixed_angle)


def block_contacts(ops, params, q) -> List[Contact]:
    """All disk-box contacts of configuration ``q`` (a sequence of scalars), one per box."""
    cos_t, sin_t = block_angle(ops, params, q)
    faces = inner_faces(params.boxes)
    return [
        disk_box(ops, q[0], q[1], q[2], q[3], cos_t, sin_t, box, params.pusher_radius, blocked, params.smoothing)
        for box, blocked in zip(params.boxes, faces)
    ]


def hull_vertices(boxes) -> Tuple[Tuple[float, float], ...]:
    """The vertices of the convex hull of a union of boxes (block frame, m, counterclockwise).

    A half-plane meets a polygon first at a vertex of its hull, so these are the block's only
    points that can touch a wall: the square's 4 corners, the T's 6 (the stem's top corners lie
    on the bar's bottom face, inside the hull)."""
    points = sorted(box_corners(boxes))

    def chain(points):
        out = []
        for p in points:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 1e-15:
                out.pop()
            out.append(p)
        return out[:-1]

    return tuple(chain(points) + chain(points[::-1]))


def box_corners(boxes) -> Tuple[Tuple[float, float], ...]:
    """Every distinct corner of the block's boxes (block frame, m): the points a convex obstacle
    can first touch, the T's inner corners included (a polygon's edge can cross them alone)."""
    return tuple(dict.fromkeys((cx + sx * hx, cy + sy * hy) for cx, cy, hx, hy in boxes
                               for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)))


def disk_disk(ops, px, py, ox, oy, radius) -> Contact:
    """Contact between a disk of ``radius`` (both radii summed, m) centred at ``px, py`` and a
    point ``ox, oy``: the gap, the unit normal from the point to the disk; no lever arm."""
    dx, dy = px - ox, py - oy
    dist = ops.sqrt(dx * dx + dy * dy + _EPS)
    return Contact(phi=dist - radius, nx=dx / dist, ny=dy / dist, rx=0.0, ry=0.0)


def point_polygon(ops, px, py, vertices):
    """Signed distance (m, negative inside) from the point ``px, py`` to a convex polygon
    (``vertices`` counterclockwise, world frame) and its gradient, the unit normal out of the
    polygon: outside, from the nearest point of the nearest edge; inside, the least deep
    edge's outward normal."""
    n = len(vertices)
    depths, normals, squares, offsets = [], [], [], []
    for i in range(n):
        (ax, ay), (bx, by) = vertices[i], vertices[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        length = math.hypot(ex, ey)
        depths.append((ey * (px - ax) - ex * (py - ay)) / length)  # outward normal (ey, -ex) / |e|
        normals.append((ey / length, -ex / length))
        t = ops.minimum(ops.maximum(((px - ax) * ex + (py - ay) * ey) / length**2, 0.0), 1.0)
        dx, dy = px - (ax + t * ex), py - (ay + t * ey)  # from the edge's nearest point
        squares.append(dx * dx + dy * dy)
        offsets.append((dx, dy))
    deepest = ranks(ops, [-d for d in depths])  # rank 0: the least deep edge
    nearest_edge = ranks(ops, squares)
    d_in = pick(ops, deepest, 0, depths)
    inside = d_in <= 0
    d_out = ops.sqrt(ops.where(inside, 1.0, pick(ops, nearest_edge, 0, squares) + _EPS))  # safe inside
    return (ops.where(inside, d_in, d_out),
            ops.where(inside, pick(ops, deepest, 0, [m[0] for m in normals]),
                      pick(ops, nearest_edge, 0, [o[0] for o in offsets]) / d_out),
            ops.where(inside, pick(ops, deepest, 0, [m[1] for m in normals]),
                      pick(ops, nearest_edge, 0, [o[1] for o in offsets]) / d_out))


def ranks(ops, keys) -> list:
    """Each key's place in ascending order (0: the smallest; ties by position), as floats.
    Counted, not chained: XLA's fusion repeats the shared operands of a chain of selects,
    which costs time exponential in its length."""
    n = len(keys)
    return [sum(ops.where(keys[j] < keys[i], 1.0, 0.0) for j in range(n) if j != i)
            + sum(ops.where(keys[j] == keys[i], 1.0, 0.0) for j in range(i)) for i in range(n)]


def pick(ops, order, k, values):
    """The value whose place in ``order`` (``ranks``) is ``k``."""
    return sum(ops.where(place == k, value, 0.0) for place, value in zip(order, values))


class Pair(NamedTuple):
    """A contact and the bodies it moves: the pusher, the block (each True or False)."""

    contact: Contact
    pusher: bool
    block: bool


NEAREST_WALLS = 2  # walls the step takes, the nearest: a block in a corner of the arena touches 2


def wall_pair_count(params) -> int:
    """How many vertex-wall pairs the step keeps: the two vertices of the hull edge that faces
    each of the ``NEAREST_WALLS`` walls nearest the block (a half-plane touches a polygon at one
    vertex or, flush, at the two of an edge)."""
    return 2 * min(NEAREST_WALLS, len(params.walls))


def world_pair_count(params) -> int:
    """How many pairs ``world_contacts`` gives for the walls and obstacles of ``params``."""
    n_boxes, n_corners = len(params.boxes), len(box_corners(params.boxes))
    return (wall_pair_count(params) + len(params.disks) * (n_boxes + 1)
            + sum(n_corners + len(vertices) * n_boxes + 1 for vertices in params.polygons))


@lru_cache(maxsize=None)
def facing_edges(boxes):
    """Which edge of the block's convex hull faces a direction (block frame): ``(bounds,
    edges)``, with a direction at angle a (rad, in (-pi, pi]) facing ``edges[k]``, k the
    number of ``bounds`` <= a; an edge is the one whose outward normal is nearest the
    direction, given as its two vertices (m)."""
    hull = hull_vertices(boxes)
    m = len(hull)
    normals = sorted((math.atan2(-(b[0] - a[0]), b[1] - a[1]), (a, b))  # outward normal (e_y, -e_x)
                     for a, b in zip(hull, hull[1:] + hull[:1]))
    bounds = []  # the bisectors of consecutive normals, each with the edge that starts there
    for i in range(m):
        mid = (normals[i][0] + normals[(i + 1) % m][0] + (2 * math.pi if i == m - 1 else 0.0)) / 2
        bounds.append((mid - 2 * math.pi if mid > math.pi else mid, normals[(i + 1) % m][1]))
    bounds.sort()
    return tuple(b for b, _ in bounds), (bounds[-1][1],) + tuple(e for _, e in bounds)


def select(ops, index, values):
    """``values[index]`` for an index that is a (traced) whole number."""
    return sum(ops.where(index == i, value, 0.0) for i, value in enumerate(values))


def wall_contacts(ops, params, q, cos_t, sin_t) -> List[Contact]:
    """For each of the ``NEAREST_WALLS`` walls (n, d) nearest the block's origin, the contacts
    of the two vertices of the hull edge facing it: phi = n . c - d with c = x_b +
    R(theta) c_local, normal -n, lever arm R(theta) c_local.  The choices (walls, edge) are
    piecewise constant, as the T's nearest features are, and counted rather than chained
    (``ranks``).  A wall beyond the two nearest can touch only a block that spans most of the
    space between them (not the T in gym-pusht's arena)."""
    bounds, edges = facing_edges(params.boxes)
    walls = [(nx, ny, d) for nx, ny, d in params.walls]
    if len(walls) > NEAREST_WALLS:
        order = ranks(ops, [nx * q[2] + ny * q[3] - d for nx, ny, d in walls])
        walls = [tuple(pick(ops, order, place, [w[k] for w in walls]) for k in range(3))
                 for place in range(NEAREST_WALLS)]
    contacts = []
    for nx, ny, d in walls:
        # the direction from the block to the wall, -R(theta)' n, in the block frame
        angle = ops.atan2(sin_t * nx - cos_t * ny, -(cos_t * nx + sin_t * ny))
        edge = sum(ops.where(angle >= b, 1.0, 0.0) for b in bounds)
        for end in (0, 1):
            vx, vy = (select(ops, edge, [e[end][axis] for e in edges]) for axis in (0, 1))
            rx, ry = cos_t * vx - sin_t * vy, sin_t * vx + cos_t * vy
            contacts.append(Contact(phi=nx * (q[2] + rx) + ny * (q[3] + ry) - d, nx=-nx, ny=-ny, rx=rx, ry=ry))
    return contacts


def world_contacts(ops, params, q) -> List[Pair]:
    """The contacts of configuration ``q`` with the walls and obstacles of ``params``, normals
    from the block (or, for the pusher's pairs, from the obstacle) to the other body:

    - the nearest walls against the vertices of the hull edge facing each
      (``wall_contacts``);
    - every disk against every box of the block (the pusher's formula, ``disk_box``), then
      against the pusher (centre distance less both radii);
    - every convex polygon against every box corner of the block (``point_polygon``), each of
      its vertices against every box (``disk_box`` of radius 0), then against the pusher.
    """
    cos_t, sin_t = block_angle(ops, params, q)
    faces = inner_faces(params.boxes)

    def on_block(vx, vy):  # a block-frame point's lever arm (world, from the block origin)
        return cos_t * vx - sin_t * vy, sin_t * vx + cos_t * vy

    pairs = [Pair(c, pusher=False, block=True) for c in wall_contacts(ops, params, q, cos_t, sin_t)]
    for ox, oy, radius in params.disks:
        for box, blocked in zip(params.boxes, faces):
            contact = disk_box(ops, ox, oy, q[2], q[3], cos_t, sin_t, box, radius, blocked, params.smoothing)
            pairs.append(Pair(contact, pusher=False, block=True))
        pairs.append(Pair(disk_disk(ops, q[0], q[1], ox, oy, radius + params.pusher_radius), pusher=True,
                          block=False))
    for vertices in params.polygons:
        for vx, vy in box_corners(params.boxes):
            rx, ry = on_block(vx, vy)
            phi, gx, gy = point_polygon(ops, q[2] + rx, q[3] + ry, vertices)
            pairs.append(Pair(Contact(phi=phi, nx=-gx, ny=-gy, rx=rx, ry=ry), pusher=False, block=True))
        for ox, oy in vertices:
            for box, blocked in zip(params.boxes, faces):
                pairs.append(Pair(disk_box(ops, ox, oy, q[2], q[3], cos_t, sin_t, box, 0.0, blocked), pusher=False,
                                  block=True))
        phi, gx, gy = point_polygon(ops, q[0], q[1], vertices)
        pairs.append(Pair(Contact(phi=phi - params.pusher_radius, nx=gx, ny=gy, rx=0.0, ry=0.0), pusher=True,
                          block=False))
    return pairs
