"""Colours and line widths of the scene, shared by the matplotlib renderer and the
JAX rasterizer so that both draw the same picture.  Line widths in points
(1/72 inch of a 4 inch wide frame of the whole workspace)."""

BACKGROUND_COLOR = "#f4f1ea"
BLOCK_COLOR = "#5b7fb5"
GOAL_COLOR = "#3a9d5d"
PUSHER_COLOR = "#d9534f"
EDGE_COLOR = "#000000"
WORLD_COLOR = "#8a8a8a"  # walls (their blocked side) and obstacles
EDGE_WIDTH = 1.0  # pt, block and pusher outlines
GOAL_WIDTH = 2.0  # pt, the goal's dashed outline
GOAL_DASHES = (3.7, 1.6)  # dash and gap per point of line width (matplotlib's "--")
FRAME_INCHES = 4.0  # the frame shows the workspace on a square this many inches wide


def rgb(color: str) -> tuple:
    """'#rrggbb' -> (r, g, b) in [0, 1]."""
    return tuple(int(color[i : i + 2], 16) / 255.0 for i in (1, 3, 5))
