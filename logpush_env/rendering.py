"""Drawing the scene with matplotlib (Agg for images; no pygame)."""
from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from .coverage import outline
from .style import (
    BACKGROUND_COLOR,
    BLOCK_COLOR,
    EDGE_COLOR,
    EDGE_WIDTH,
    FRAME_INCHES,
    GOAL_COLOR,
    GOAL_WIDTH,
    PUSHER_COLOR,
    WORLD_COLOR,
)

FORCE_SCALE = 0.05  # m of arrow per N


def block_polygon(boxes, pose) -> np.ndarray:
    """The block's outline in the world for pose (x, y, theta): (n, 2), m."""
    x, y, theta = pose
    c, s = np.cos(theta), np.sin(theta)
    return outline(boxes) @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def draw_world(ax, params):
    """Draw the model's walls (their blocked side, filled) and obstacles (filled, black edge)."""
    far = 4.0 * params.workspace  # m: a wall's blocked side is drawn as a square this far out
    for nx, ny, d in params.walls:
        n, t = np.array([nx, ny]), np.array([-ny, nx])
        p0 = d * n
        side = [p0 + far * t, p0 - far * t, p0 - far * t - far * n, p0 + far * t - far * n]
        ax.add_patch(Polygon(side, closed=True, fc=WORLD_COLOR, ec="none", snap=False))
    for x, y, a in params.disks:
        ax.add_patch(Circle((x, y), a, fc=WORLD_COLOR, ec=EDGE_COLOR, lw=EDGE_WIDTH, snap=False))
    for vertices in params.polygons:
        ax.add_patch(Polygon(np.asarray(vertices), closed=True, fc=WORLD_COLOR, ec=EDGE_COLOR, lw=EDGE_WIDTH, snap=False))


def draw_scene(ax, params, block, pusher, goal=None, forces=None, title=None):
    """Draw on a matplotlib axis: the walls and obstacles, the goal outline (dashed), the block at pose ``block``
    (x, y, theta), the pusher at ``pusher`` (x, y) and, optionally, the contact
    forces on the block (n_pairs, 2), N, as arrows at the pusher."""
    w = params.workspace
    ax.set_xlim(-w, w)
    ax.set_ylim(-w, w)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    draw_world(ax, params)
    if goal is not None:
        ax.add_patch(Polygon(block_polygon(params.boxes, goal), closed=True, fill=False, ec=GOAL_COLOR, lw=GOAL_WIDTH, ls="--"))
    ax.add_patch(Polygon(block_polygon(params.boxes, block), closed=True, fc=BLOCK_COLOR, ec=EDGE_COLOR, lw=EDGE_WIDTH))
    ax.add_patch(Circle(pusher, float(params.pusher_radius), fc=PUSHER_COLOR, ec=EDGE_COLOR, lw=EDGE_WIDTH))
    if forces is not None:
        for f in np.asarray(forces):
            if np.linalg.norm(f) * FORCE_SCALE > 1e-3:
                ax.arrow(pusher[0], pusher[1], *(f * FORCE_SCALE), width=0.004, color="k", length_includes_head=True)
    if title:
        ax.set_title(title, fontsize=9)


class Renderer:
    """Renders scenes to RGB arrays (H, W, 3) uint8 with an off-screen figure."""

    def __init__(self, size: int = 512):
        self.size = size
        self.figure = Figure(figsize=(FRAME_INCHES, FRAME_INCHES), dpi=size / FRAME_INCHES)
        self.canvas = FigureCanvasAgg(self.figure)
        self.axes = self.figure.add_axes([0, 0, 1, 1])

    def render(self, params, block, pusher, goal=None, forces=None) -> np.ndarray:
        self.axes.clear()
        self.axes.set_facecolor(BACKGROUND_COLOR)
        draw_scene(self.axes, params, block, pusher, goal, forces)
        for spine in self.axes.spines.values():  # the frame is the workspace itself, unframed
            spine.set_visible(False)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def block_pose(params, q) -> np.ndarray:
    """(x, y, theta) of the block in configuration ``q``."""
    return np.array([q[2], q[3], q[4] if params.rotation else params.fixed_angle])


def draw_trajectory(ax, params, states, goal=None, snapshots: int = 6, title=None):
    """Snapshots of a trajectory (T + 1, nq), faded from old to new, and the pusher's path."""
    states = np.asarray(states)
    draw_scene(ax, params, block_pose(params, states[-1]), states[-1, :2], goal, title=title)
    for k, i in enumerate(np.linspace(0, len(states) - 1, snapshots).astype(int)[:-1]):
        alpha = 0.15 + 0.5 * k / snapshots
        ax.add_patch(Polygon(block_polygon(params.boxes, block_pose(params, states[i])), fc=BLOCK_COLOR, alpha=alpha))
        ax.add_patch(Circle(states[i, :2], float(params.pusher_radius), fc=PUSHER_COLOR, alpha=alpha))
    ax.plot(states[:, 0], states[:, 1], color=PUSHER_COLOR, lw=1, alpha=0.8)
