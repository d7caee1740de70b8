"""Model parameters and task presets (SI units throughout).

``ModelParams`` is an immutable JAX pytree: the numeric fields are leaves (so a
batch of them can be ``vmap``-ed, and ``rho`` can be differentiated), the shape
of the block (its boxes) and the model's structure are static.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Tuple

import jax
import numpy as np

from .geometry import world_pair_count
from .gym_frame import WALLS_PX, points_to_logpush

Box = Tuple[float, float, float, float]  # (centre x, centre y, half-width, half-height), block frame, m
Wall = Tuple[float, float, float]  # (normal x, normal y, d): the free side n . x >= d, world frame, unit n, d in m
Disk = Tuple[float, float, float]  # (centre x, centre y, radius): a fixed disk obstacle, world frame, m
Polygon = Tuple[Tuple[float, float], ...]  # a fixed convex obstacle's vertices, counterclockwise, world frame, m

_LEAVES = ("h", "k_a", "mass", "inertia", "mu", "rho", "pusher_radius", "u_max", "com_x", "com_y")
_STATIC = ("boxes", "rotation", "friction", "fixed_angle", "workspace", "smoothing", "substeps", "walls", "disks",
           "polygons", "name")


@dataclasses.dataclass(frozen=True)
class ModelParams:
    """Parameters of one quasi-dynamic step.

    h: step length, s.  k_a: actuated (pusher) stiffness, N/m.  mass: block
    mass, kg.  inertia: block moment of inertia about its centre of mass, kg m^2.
    mu: pusher-block friction coefficient (used when ``friction``).  rho:
    log-barrier weight, N m (``lambda * s = rho``).  pusher_radius: m.
    u_max: bound on each component of the commanded pusher displacement per
    step, m.  boxes: the block as a union of boxes in the block frame, whose
    origin is the block's area centroid.  com_x, com_y: the centre of mass in the
    block frame, m (0, 0: the area centroid, a uniform block); the block turns about it.  rotation: whether the block turns
    (q has 5 entries) or keeps ``fixed_angle`` (q has 4).  workspace: half
    width of the square workspace centred at the origin, m.  smoothing: 0 for
    the exact signed distance, or a length (m) on which the distance outside
    the boxes is made infinitely differentiable (corners rounded on that
    scale; see ``geometry.disk_box``); useful for gradient-based planners.
    substeps: how many times a step linearises the contact anew, each solve moving the
    pusher ``u / substeps`` with the same quadratic cost (1: the paper's single solve).  The
    single solve linearises the gaps at the step's start, so a pusher that sweeps past a
    corner can push through the corner's tangent line without touching the block; more
    substeps shrink that, while a force at a distance (``rho`` / gap) acts once per substep.
    The planners transcribe one solve per step and take only ``substeps = 1``.
    walls: fixed half-planes the block stays in (``Wall``: unit normal into the free side and
    offset, m; the pusher passes through them, as gym-pusht's kinematic agent does).  disks,
    polygons: fixed obstacles (``Disk``, convex ``Polygon``) that neither block nor pusher
    enters.  All are further contact pairs of the same step (``geometry.world_contacts``),
    frictional with the same ``mu`` when ``friction``; default none, and then the step is
    exactly the one without them.
    """

    h: float = 0.1
    k_a: float = 100.0
    mass: float = 1.0
    inertia: float = 0.0
    mu: float = 0.0
    rho: float = 1e-4
    pusher_radius: float = 0.025
    u_max: float = 0.02
    com_x: float = 0.0
    com_y: float = 0.0
    boxes: Tuple[Box, ...] = ((0.0, 0.0, 0.05, 0.05),)
    rotation: bool = False
    friction: bool = False
    fixed_angle: float = 0.0
    workspace: float = 0.4
    smoothing: float = 0.0
    substeps: int = 1
    walls: Tuple[Wall, ...] = ()
    disks: Tuple[Disk, ...] = ()
    polygons: Tuple[Polygon, ...] = ()
    name: str = "custom"

    def __post_init__(self):
        # JAX rebuilds the object with tracers and placeholders: check plain numbers only
        for field in ("h", "k_a", "mass", "pusher_radius", "u_max", "workspace", "rho"):
            _check_positive(field, getattr(self, field))
        if self.rotation:
            _check_positive("inertia", self.inertia)
        if not (_is_number(self.smoothing) and math.isfinite(self.smoothing) and self.smoothing >= 0):
            raise ValueError(f"smoothing must be a finite length >= 0 (m), got {self.smoothing!r}")
        if not (isinstance(self.substeps, (int, np.integer)) and not isinstance(self.substeps, bool)
                and self.substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        for field in ("com_x", "com_y"):
            value = getattr(self, field)
            if _is_number(value) and not math.isfinite(value):
                raise ValueError(f"{field} must be a finite length (m), got {value!r}")
        if _is_number(self.mu) and not (math.isfinite(self.mu) and self.mu >= 0):
            raise ValueError(f"mu must be a finite number >= 0, got {self.mu!r}")
        if self.friction and not self.rotation:
            raise ValueError("friction needs rotation=True (a translating block needs no tangential force)")
        object.__setattr__(self, "walls", tuple(_check_wall(w) for w in _sequence("walls", self.walls)))
        object.__setattr__(self, "disks", tuple(_check_disk(d) for d in _sequence("disks", self.disks)))
        object.__setattr__(self, "polygons", tuple(_check_polygon(p) for p in _sequence("polygons", self.polygons)))

    @property
    def pusher_bound(self) -> float:
        """Half width (m) of the square the pusher's centre is kept in: the workspace less its radius."""
        return self.workspace - self.pusher_radius

    @property
    def nq(self) -> int:
        """Size of q: pusher (2) + block position (2) + angle (1 if rotation)."""
        return 5 if self.rotation else 4

    @property
    def n_pairs(self) -> int:
        """Number of pusher-block contact pairs (one per box of the block): the pairs whose
        forces the env reports."""
        return len(self.boxes)

    @property
    def n_world_pairs(self) -> int:
        """Number of contact pairs with the walls and obstacles (``geometry.world_contacts``)."""
        return world_pair_count(self)

    @property
    def n_rows(self) -> int:
        """Number of constraint rows, the pusher-block pairs' first: one per pair, or two
        friction-cone edges per pair."""
        return (self.n_pairs + self.n_world_pairs) * (2 if self.friction else 1)

    def replace(self, **changes) -> "ModelParams":
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - set(_LEAVES) - set(_STATIC)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _sequence(field, value) -> tuple:
    """``value`` as a tuple, or a ValueError naming ``field`` when it is not a sequence."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise ValueError(f"{field} must be a sequence, got {value!r}")
    return tuple(value)


def _check_wall(wall) -> Wall:
    """A wall as a tuple of floats, or a ValueError naming it."""
    values = _floats("wall", wall, 3, "(normal x, normal y, d)")
    if abs(math.hypot(values[0], values[1]) - 1.0) > 1e-9:
        raise ValueError(f"a wall's normal must be a unit vector, got wall {wall!r} (|n| = {math.hypot(*values[:2])})")
    return values


def _check_disk(disk) -> Disk:
    """A disk obstacle as a tuple of floats, or a ValueError naming it."""
    values = _floats("disk", disk, 3, "(centre x, centre y, radius)")
    if not values[2] > 0:
        raise ValueError(f"a disk's radius must be > 0 (m), got disk {disk!r}")
    return values


def _check_polygon(polygon) -> Polygon:
    """A convex polygon obstacle as a tuple of (x, y) float pairs, or a ValueError naming it:
    at least 3 vertices, counterclockwise, every turn strictly convex."""
    try:
        vertices = tuple(_floats("polygon vertex", v, 2, "(x, y)") for v in polygon)
    except TypeError:
        raise ValueError(f"a polygon must be a sequence of (x, y) vertices, got {polygon!r}") from None
    n = len(vertices)
    if n < 3:
        raise ValueError(f"a polygon needs at least 3 vertices, got polygon {polygon!r}")
    for i in range(n):
        (ax, ay), (bx, by), (cx, cy) = vertices[i], vertices[(i + 1) % n], vertices[(i + 2) % n]
        if (bx - ax) * (cy - by) - (by - ay) * (cx - bx) <= 1e-12:
            raise ValueError(f"a polygon must be convex with its vertices counterclockwise, got polygon {polygon!r} "
                             f"(vertex {(i + 1) % n} does not turn left)")
    return vertices


def _floats(kind, value, n, layout) -> tuple:
    """``n`` finite numbers as floats, or a ValueError naming ``value``."""
    try:
        values = tuple(value)
    except TypeError:
        values = ()
    if len(values) != n or not all(_is_number(v) and math.isfinite(v) for v in values):
        raise ValueError(f"a {kind} must be {n} finite numbers {layout}, got {value!r}")
    return tuple(float(v) for v in values)


def _check_positive(name, value):
    if not _is_number(value) and not isinstance(value, str):
        return
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


jax.tree_util.register_dataclass(ModelParams, data_fields=list(_LEAVES), meta_fields=list(_STATIC))


def block_area(boxes) -> float:
    """Area of a union of interior-disjoint boxes, m^2."""
    return sum(4.0 * hx * hy for _, _, hx, hy in boxes)


def block_inertia(boxes, mass) -> float:
    """Moment of inertia of a uniform block of ``mass`` kg about the frame origin, kg m^2."""
    area = block_area(boxes)
    total = 0.0
    for cx, cy, hx, hy in boxes:
        m = mass * 4.0 * hx * hy / area
        total += m * ((2 * hx) ** 2 + (2 * hy) ** 2) / 12.0 + m * (cx**2 + cy**2)
    return total


def t_boxes(bar=(0.20, 0.05), stem=(0.05, 0.15)) -> Tuple[Box, Box]:
    """The T (bar on top of stem; sizes are full width x height, m), centred on its area centroid."""
    (bw, bh), (sw, sh) = bar, stem
    bar_y, stem_y = sh + bh / 2, sh / 2
    centroid = (bw * bh * bar_y + sw * sh * stem_y) / (bw * bh + sw * sh)
    return ((0.0, bar_y - centroid, bw / 2, bh / 2), (0.0, stem_y - centroid, sw / 2, sh / 2))


def gym_arena_walls() -> Tuple[Wall, Wall, Wall, Wall]:
    """gym-pusht's arena as LogPush walls: the inner faces of its four wall segments
    (``gym_frame.WALLS_PX``) mapped to LogPush's frame (m), normals pointing into the arena.
    Usable with every preset: ``preset(name, walls=gym_arena_walls())``."""
    low, high = points_to_logpush(np.full(2, WALLS_PX[0])), points_to_logpush(np.full(2, WALLS_PX[1]))
    # the map reflects through a point: gym-pusht's faces at 7 px bound LogPush's x and y from above
    return ((1.0, 0.0, float(high[0])), (-1.0, 0.0, -float(low[0])),
            (0.0, 1.0, float(high[1])), (0.0, -1.0, -float(low[1])))


PRESETS = ("box", "pusht_norot", "pusht", "pusht_gym")
GOAL_ANGLE = math.pi / 4


def preset(name: str, **overrides) -> ModelParams:
    """The task presets.

    - ``box``: a ball pushing a 0.1 m square box that translates only (the paper's Fig. 1).
    - ``pusht_norot``: push-T without rotation (held at 45 deg, the goal angle) and without friction.
    - ``pusht``: push-T with rotation and friction (mu = 0.5, cone as two edges per pair).
    - ``pusht_gym``: push-T calibrated to gym-pusht (``logpush calibrate``, docs/calibration.md):
      frictionless, a stiff pusher, gym-pusht's moment of inertia and a centre of mass 6 mm
      from the area centroid along the stem, at the fitted rho.
    """
    if name == "box":
        params = ModelParams(boxes=((0.0, 0.0, 0.05, 0.05),), name=name)
    elif name == "pusht_norot":
        params = ModelParams(boxes=t_boxes(), fixed_angle=GOAL_ANGLE, name=name)
    elif name == "pusht":
        boxes = t_boxes()
        params = ModelParams(
            boxes=boxes, rotation=True, friction=True, mu=0.5, inertia=block_inertia(boxes, 1.0), name=name
        )
    elif name == "pusht_gym":
        params = ModelParams(boxes=t_boxes(), rotation=True, k_a=1500.0, inertia=0.0082, rho=3.4e-5, com_y=-0.006,
                             name=name)
    else:
        raise ValueError(f"unknown preset {name!r}; choose one of {PRESETS}")
    return params.replace(**overrides) if overrides else params
