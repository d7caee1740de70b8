"""The hard push-T tasks: contact with the world (walls, obstacles) on the way to the goal.

Three kinds, each with one fixed geometry (so each compiles once) and per-seed start and goal:

- ``obstacle``: a disk and a square between start and goal, placed so that the block moved
  straight from its start pose to the goal's (position and angle interpolated) hits one;
- ``wall``: a square arena of walls ``ARENA`` from the centre, inside the workspace (whose
  pusher can then not get behind a block on a wall), the goal 1 mm from a wall or from
  both walls of a corner, so the push ends on the wall's contact;
- ``slot``: the goal T's stem in a pocket (two square posts either side and a floor wall)
  with ``SLOT_CLEARANCE`` on each side.

Task ``seed`` has kind ``KINDS[seed % 3]`` (``kind_of``) and is drawn by ``make_task`` from
``numpy.random.default_rng(seed)``: deterministic per seed.  Every task passes
``check_configuration`` (no overlap of block, pusher and the world at the start, a goal
pose free of the world) by construction; ``check_task`` also checks what makes its kind
hard.  Lengths in m, angles in rad.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon

from .params import ModelParams, preset
from .rendering import block_polygon

KINDS = ("obstacle", "wall", "slot")
TOUCH = 5e-4  # m: least gap between block, pusher and world that counts as no overlap
START_CLEARANCE = 5e-3  # m: least gap between the start block and the pusher or the world
WALL_GAP = 1e-3  # m: the wall task's goal to its wall(s)
SLOT_CLEARANCE = 3e-3  # m: the slot task's gap between the goal T's stem and the pocket
STRAIGHT_SAMPLES = 40  # poses along the straight push checked against the obstacles
_ATTEMPTS = 1000
_FAR = 4.0  # m: half width of the region a wall's blocked side is clipped to (shapely)

ARENA = 0.36  # m: the wall kind's walls |x|, |y| <= ARENA (the pusher's centre reaches 0.375)
ARENA_WALLS = ((1.0, 0.0, -ARENA), (-1.0, 0.0, -ARENA), (0.0, 1.0, -ARENA), (0.0, -1.0, -ARENA))
# obstacle kind: a disk at the centre and a square above it (m)
OBSTACLE_DISKS = ((0.0, -0.04, 0.06),)
OBSTACLE_POLYGONS = (((-0.05, 0.12), (0.05, 0.12), (0.05, 0.2), (-0.05, 0.2)),)


def _t_extent(params: ModelParams):
    """The T's stem half width, stem bottom and bar bottom in its frame (m)."""
    (_, bar_y, _, bar_hy), (_, stem_y, stem_hx, stem_hy) = params.boxes
    return stem_hx, stem_y - stem_hy, bar_y - bar_hy


def slot_geometry(params: ModelParams):
    """The slot kind's goal pose (3,) and its pocket: (walls, polygons).  The goal T stands
    upright (bar on top) at x = 0 with its stem's bottom at y = -0.3 m; two square posts
    0.05 m wide flank the stem up to the bar, and a floor wall closes the pocket, each
    ``SLOT_CLEARANCE`` from the goal T."""
    stem_hx, stem_bottom, bar_bottom = _t_extent(params)
    goal = np.array([0.0, -0.3 - stem_bottom, 0.0])
    c = SLOT_CLEARANCE
    floor, top = -0.3 - c, goal[1] + bar_bottom - c
    inner, outer = stem_hx + c, stem_hx + c + 0.05
    right = ((inner, floor - 0.02), (outer, floor - 0.02), (outer, top), (inner, top))
    left = ((-outer, floor - 0.02), (-inner, floor - 0.02), (-inner, top), (-outer, top))
    return goal, ((0.0, 1.0, floor),), (left, right)


def kind_of(seed: int) -> str:
    """The kind of task ``seed`` (an int >= 0)."""
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"a hard task's seed must be an int >= 0, got {seed!r}")
    return KINDS[int(seed) % len(KINDS)]


def kind_params(kind: str, base: ModelParams | None = None) -> ModelParams:
    """``base`` (default: the ``pusht`` preset) with the world of task kind ``kind``."""
    base = preset("pusht") if base is None else base
    if kind == "obstacle":
        return base.replace(walls=(), disks=OBSTACLE_DISKS, polygons=OBSTACLE_POLYGONS)
    if kind == "wall":
        return base.replace(walls=ARENA_WALLS, disks=(), polygons=())
    if kind == "slot":
        _, walls, polygons = slot_geometry(base)
        return base.replace(walls=walls, disks=(), polygons=polygons)
    raise ValueError(f"unknown hard task kind {kind!r}; choose one of {KINDS}")


class HardTask(NamedTuple):
    """kind, seed, model with its world, start configuration q0 (5,) and goal pose (3,)."""

    kind: str
    seed: int
    params: ModelParams
    q0: np.ndarray
    goal: np.ndarray


def world_shapes(params: ModelParams):
    """The world as shapely shapes: ``(name, shape, holds_pusher)`` per wall (its blocked
    side, clipped to a large square), disk and polygon."""
    shapes = []
    for i, (nx, ny, d) in enumerate(params.walls):
        n, t = np.array([nx, ny]), np.array([-ny, nx])
        p0 = d * n
        corners = [p0 + _FAR * t, p0 - _FAR * t, p0 - _FAR * t - _FAR * n, p0 + _FAR * t - _FAR * n]
        shapes.append((f"wall {i} {params.walls[i]}", ShapelyPolygon(corners), False))
    for i, (x, y, a) in enumerate(params.disks):
        shapes.append((f"disk {i} {params.disks[i]}", Point(x, y).buffer(a, 64), True))
    for i, polygon in enumerate(params.polygons):
        shapes.append((f"polygon {i}", ShapelyPolygon(polygon), True))
    return shapes


def block_shape(params: ModelParams, pose) -> ShapelyPolygon:
    """The block at ``pose`` (x, y, theta) as a shapely polygon."""
    return ShapelyPolygon(block_polygon(params.boxes, np.asarray(pose, float)))


def check_configuration(params: ModelParams, q, goal, clearance: float = TOUCH) -> None:
    """A ValueError naming the overlap when, in configuration ``q`` (nq,) with ``goal``
    (x, y, theta), the block comes within ``clearance`` (m) of the pusher or the world, the
    pusher within ``TOUCH`` of an obstacle or out of its bound, or the goal block within
    ``TOUCH`` of the world."""
    q, goal = np.asarray(q, float), np.asarray(goal, float)
    pose = np.array([q[2], q[3], q[4] if params.rotation else params.fixed_angle])
    block, pusher = block_shape(params, pose), Point(q[:2]).buffer(float(params.pusher_radius), 64)
    goal_block = block_shape(params, goal)
    if block.distance(pusher) < clearance:
        raise ValueError(f"the pusher at {q[:2]} is within {clearance} m of the block at {pose}")
    if np.max(np.abs(q[:2])) > params.pusher_bound + 1e-12:
        raise ValueError(f"the pusher at {q[:2]} is outside its bound {params.pusher_bound} m")
    for name, shape, holds_pusher in world_shapes(params):
        if block.distance(shape) < clearance:
            raise ValueError(f"the block at {pose} is within {clearance} m of {name}")
        if holds_pusher and pusher.distance(shape) < TOUCH:
            raise ValueError(f"the pusher at {q[:2]} overlaps {name}")
        if goal_block.distance(shape) < TOUCH:
            raise ValueError(f"the goal {goal} overlaps {name}")


def straight_push_collides(params: ModelParams, q, goal) -> bool:
    """Whether the block moved straight from its pose in ``q`` to ``goal`` (position and
    angle interpolated linearly, the shorter way round) meets a disk or polygon."""
    start = np.array([q[2], q[3], q[4]])
    turn = (goal[2] - start[2] + math.pi) % (2 * math.pi) - math.pi
    obstacles = [shape for _, shape, holds_pusher in world_shapes(params) if holds_pusher]
    for s in np.linspace(0.0, 1.0, STRAIGHT_SAMPLES):
        pose = start + s * np.array([goal[0] - start[0], goal[1] - start[1], turn])
        if any(block_shape(params, pose).intersects(o) for o in obstacles):
            return True
    return False


def _wall_goal(params: ModelParams, rng) -> np.ndarray:
    """A goal ``WALL_GAP`` from one wall or, half the time, from the two walls of a corner."""
    walls = params.walls
    pair = ([(0, 2), (0, 3), (1, 2), (1, 3)][rng.integers(4)] if rng.random() < 0.5 else (int(rng.integers(4)),))
    theta = rng.uniform(-math.pi, math.pi)
    local = block_polygon(params.boxes, np.array([0.0, 0.0, theta]))
    x = rng.uniform(-0.15, 0.15, 2)
    for i in pair:  # the walls are axis-aligned: move the nearest vertex to WALL_GAP from each
        n, d = np.array(walls[i][:2]), walls[i][2]
        axis = int(np.argmax(np.abs(n)))
        x[axis] = (d + WALL_GAP - np.min(local @ n)) / n[axis]
    return np.array([x[0], x[1], theta])


def _draw(kind: str, params: ModelParams, rng):
    """One candidate (q0, goal) of ``kind``, not yet checked."""
    w = params.workspace
    if kind == "obstacle":
        a, turn = rng.uniform(-math.pi, math.pi), rng.uniform(-0.4, 0.4)
        goal_xy = rng.uniform(0.22, 0.28) * np.array([math.cos(a), math.sin(a)])
        start_xy = -rng.uniform(0.22, 0.28) * np.array([math.cos(a + turn), math.sin(a + turn)])
        goal = np.array([*goal_xy, rng.uniform(-math.pi, math.pi)])
    elif kind == "wall":
        goal = _wall_goal(params, rng)
        start_xy = rng.uniform(-0.15, 0.15, 2)
    else:
        goal = slot_geometry(params)[0]
        start_xy = np.array([rng.uniform(-0.2, 0.2), rng.uniform(0.05, 0.2)])
    pusher = rng.uniform(-0.64 * w, 0.64 * w, 2)
    return np.array([*pusher, *start_xy, rng.uniform(-math.pi, math.pi)]), goal


def make_task(seed: int, base: ModelParams | None = None) -> HardTask:
    """Hard task ``seed`` (kind ``kind_of(seed)``) on ``base`` (default: ``pusht``): the first
    candidate of its generator that is valid (``check_task``)."""
    kind = kind_of(seed)
    params = kind_params(kind, base)
    rng = np.random.default_rng(int(seed))
    for _ in range(_ATTEMPTS):
        q0, goal = _draw(kind, params, rng)
        try:
            check_task(HardTask(kind, int(seed), params, q0, goal))
        except ValueError:
            continue
        return HardTask(kind, int(seed), params, q0, goal)
    raise RuntimeError(f"no valid {kind} task for seed {seed} in {_ATTEMPTS} draws")


def check_task(task: HardTask) -> None:
    """A ValueError naming what is wrong with ``task``: an overlap (``check_configuration``,
    the start ``START_CLEARANCE`` clear), or a kind that is not hard: an obstacle task whose
    straight push misses the obstacles, a wall task whose goal is not ``WALL_GAP`` from a
    wall, a slot task whose goal is not the pocket's."""
    check_configuration(task.params, task.q0, task.goal, START_CLEARANCE)
    if task.kind == "obstacle" and not straight_push_collides(task.params, task.q0, task.goal):
        raise ValueError(f"obstacle task {task.seed}: the straight push from {task.q0[2:]} to {task.goal} is free")
    if task.kind == "wall":
        goal_block = block_shape(task.params, task.goal)
        gaps = [goal_block.distance(shape) for _, shape, _ in world_shapes(task.params)]
        if min(gaps) > 2 * WALL_GAP:
            raise ValueError(f"wall task {task.seed}: the goal {task.goal} is {min(gaps)} m from the nearest wall")
    if task.kind == "slot" and not np.allclose(task.goal, slot_geometry(task.params)[0]):
        raise ValueError(f"slot task {task.seed}: the goal {task.goal} is not the pocket's")
