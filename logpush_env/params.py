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

Box = Tuple[float, float, float, float]  # (centre x, centre y, half-width, half-height), block frame, m

_LEAVES = ("h", "k_a", "mass", "inertia", "mu", "rho", "pusher_radius", "u_max", "com_x", "com_y")
_STATIC = ("boxes", "rotation", "friction", "fixed_angle", "workspace", "smoothing", "substeps", "name")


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
        """Number of contact pairs (one per box of the block)."""
        return len(self.boxes)

    @property
    def n_rows(self) -> int:
        """Number of constraint rows: one per pair, or two friction-cone edges per pair."""
        return self.n_pairs * (2 if self.friction else 1)

    def replace(self, **changes) -> "ModelParams":
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - set(_LEAVES) - set(_STATIC)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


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
