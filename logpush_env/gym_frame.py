"""gym-pusht's frame and LogPush's: the constants of gym-pusht's scene (px) and the map of
points, block poses and states between the two frames (a point reflection through the
gym-pusht goal T's area centroid C, scaled by 1 / ``SCALE``; see ``gym_pusht``).  Plain
numpy: the rasterizer of gym-pusht-style frames uses it without importing gym-pusht.
"""
from __future__ import annotations

import math

import numpy as np

SCALE = 600.0  # px per m
GOAL_PX = np.array([256.0, 256.0, math.pi / 4])  # gym-pusht's goal: its block origin (px) and angle (rad)
BAR, STEM = (120.0, 30.0), (30.0, 90.0)  # gym-pusht's boxes, width x height, px (bar at y in [0, 30])
CENTROID_PX = (BAR[0] * BAR[1] * BAR[1] / 2 + STEM[0] * STEM[1] * (BAR[1] + STEM[1] / 2)) / (
    BAR[0] * BAR[1] + STEM[0] * STEM[1])  # the T's area centroid on gym-pusht's block y axis, px (40.71)


def _rot(theta) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


CENTRE_PX = GOAL_PX[:2] + _rot(GOAL_PX[2]) @ np.array([0.0, CENTROID_PX])  # C: the LogPush origin in px


def points_to_logpush(points_px) -> np.ndarray:
    """gym-pusht points (..., 2), px, to LogPush's world frame, m."""
    return -(np.asarray(points_px, float) - CENTRE_PX) / SCALE


def points_to_gym(points_m) -> np.ndarray:
    """LogPush points (..., 2), m, to gym-pusht's frame, px (inverse of ``points_to_logpush``)."""
    return CENTRE_PX - SCALE * np.asarray(points_m, float)


def pose_to_logpush(pose_px) -> np.ndarray:
    """gym-pusht block pose (X, Y, theta) (its body origin, px; rad) to LogPush's
    (x, y, theta) of the area centroid (m; theta wrapped to [-pi, pi))."""
    x, y, theta = (float(v) for v in pose_px)
    # the centroid is the origin + R(theta) (0, CENTROID_PX), then the point map
    cx, cy = x - math.sin(theta) * CENTROID_PX, y + math.cos(theta) * CENTROID_PX
    return np.array([(CENTRE_PX[0] - cx) / SCALE, (CENTRE_PX[1] - cy) / SCALE,
                     (theta + math.pi) % (2 * math.pi) - math.pi])


def pose_to_gym(pose_m) -> np.ndarray:
    """LogPush block pose (x, y, theta) (m, rad) to gym-pusht's (X, Y, theta) (px, rad)."""
    x, y, theta = np.asarray(pose_m, float)
    origin = points_to_gym([x, y]) - _rot(theta) @ np.array([0.0, CENTROID_PX])
    return np.append(origin, theta)


def state_to_logpush(state_px) -> np.ndarray:
    """gym-pusht's state (agent x, y, block X, Y, theta) to LogPush push-T's q (5,), m and rad."""
    state_px = np.asarray(state_px, float)
    return np.concatenate([points_to_logpush(state_px[:2]), pose_to_logpush(state_px[2:5])])


def state_to_gym(q) -> np.ndarray:
    """LogPush push-T's q (5,) to gym-pusht's state (agent x, y, block X, Y, theta), px and rad."""
    q = np.asarray(q, float)
    return np.concatenate([points_to_gym(q[:2]), pose_to_gym(q[2:5])])


WALLS_PX = (7.0, 504.0)  # gym-pusht's walls' inner faces (segments at 5 and 506 px, radius 2), both axes
