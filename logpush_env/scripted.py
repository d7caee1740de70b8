"""A scripted push: the pusher starts behind the block and drives straight
through (or beside) the block's centre.  The built-in demo and a physics check."""
from __future__ import annotations

import math
from typing import NamedTuple

import jax
import numpy as np

from .dynamics import step
from .params import ModelParams


class Rollout(NamedTuple):
    """States (T + 1, nq), forces per row (T, n_rows) N, iterations (T,), converged (T,),
    smallest gap per state (T + 1,) m."""

    states: np.ndarray
    forces: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    min_gaps: np.ndarray


def push_start(
    params: ModelParams, angle: float = 0.0, offset: float = 0.0, block=(0.0, -0.15), standoff: float = 0.03
) -> np.ndarray:
    """A start with the block at ``block`` (m) turned by ``angle`` and the pusher
    ``standoff`` m behind its lowest point (block frame -y), ``offset`` m to the side."""
    lowest = min(cy - hy for _, cy, _, hy in params.boxes)
    local = np.array([offset, lowest - params.pusher_radius - standoff])
    c, s = math.cos(angle), math.sin(angle)
    pusher = np.array([[c, -s], [s, c]]) @ local + np.asarray(block)
    return np.concatenate([pusher, block] + ([[angle]] if params.rotation else []))


def rollout(params: ModelParams, q0, controls) -> Rollout:
    """Simulate ``controls`` (T, 2), m per step, from ``q0`` with warm-started solves."""
    from .functional import min_gap

    jitted = jax.jit(step)
    gap = jax.jit(min_gap)
    q, sigma = np.asarray(q0, float), None
    states, forces, its, conv, gaps = [q], [], [], [], [float(gap(params, q))]
    for u in np.asarray(controls, float):
        result = jitted(params, q, u, sigma)
        q, sigma = np.asarray(result.q_next), result.sigma
        states.append(q)
        forces.append(np.asarray(result.lam))
        its.append(int(result.iterations))
        conv.append(bool(result.converged))
        gaps.append(float(gap(params, q)))
    return Rollout(np.array(states), np.array(forces), np.array(its), np.array(conv), np.array(gaps))


def push_actions(angle: float, steps: int) -> np.ndarray:
    """Full-speed env actions (steps, 2) along the +y axis of a block turned by ``angle``."""
    return np.tile([-math.sin(angle), math.cos(angle)], (steps, 1))


def straight_push(params: ModelParams, steps: int = 40, angle: float = 0.0, offset: float = 0.0, **start) -> Rollout:
    """Drive the pusher at full speed along the block's +y axis for ``steps`` steps
    (``angle`` is the block's start angle; without rotation its fixed angle is used)."""
    angle = angle if params.rotation else params.fixed_angle
    q0 = push_start(params, angle, offset, **start)
    return rollout(params, q0, push_actions(angle, steps) * float(params.u_max))
