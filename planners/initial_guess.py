"""The initial guess: a heuristic push, simulated by the env's own step.

The pusher travels at full speed around the block (on a circle that clears it)
to a point behind it on the line from the goal through the block, then pushes
straight toward the goal and stops when the block should have arrived.  The
guess is rolled through the simulator at the first round's rho, so it is
dynamically feasible (all step residuals vanish) and IPOPT starts on the
constraint manifold rather than far from it; sigma comes from the simulated
contact forces.  Why this push: it moves the block the right way from the first
iteration, while a zero guess leaves the pusher where no gradient reaches it.
"""
from __future__ import annotations

import math

import numpy as np

from logpush_env.rendering import block_polygon, block_pose
from logpush_env.scripted import rollout

CLEARANCE = 0.015  # m, pusher-block clearance kept while travelling around the block
ARC_STEP = 0.2  # rad between waypoints on the circle around the block


def waypoints(params, q, goal) -> np.ndarray:
    """Pusher waypoints (n, 2), m: out to the clearing circle, along it to behind the
    block, in to the contact point, then the push toward ``goal`` (x, y)."""
    pose = block_pose(params, q)
    centre, pusher = pose[:2], np.asarray(q[:2], float)
    outline = block_polygon(params.boxes, pose)
    to_goal = np.asarray(goal[:2], float) - centre
    dist = float(np.linalg.norm(to_goal))
    d = to_goal / dist if dist > 1e-9 else np.array([math.cos(pose[2] + math.pi / 2), math.sin(pose[2] + math.pi / 2)])
    radius = float(np.max(np.linalg.norm(outline - centre, axis=1))) + params.pusher_radius + CLEARANCE
    behind = float(np.max((centre - outline) @ d)) + params.pusher_radius + CLEARANCE  # rear extent along -d
    contact = centre - d * behind
    points = [pusher]
    rel = pusher - centre
    if np.linalg.norm(rel) < radius:
        rel = rel / max(np.linalg.norm(rel), 1e-9) * radius
    points.append(centre + rel)
    a0, a1 = math.atan2(rel[1], rel[0]), math.atan2(-d[1], -d[0])
    turn = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
    for a in np.linspace(a0, a0 + turn, max(2, int(abs(turn) / ARC_STEP) + 1))[1:]:
        points.append(centre + radius * np.array([math.cos(a), math.sin(a)]))
    points.append(contact)
    points.append(contact + d * dist)
    return np.clip(np.array(points), -params.pusher_bound, params.pusher_bound)


def follow(points, start, u_max: float, steps: int) -> np.ndarray:
    """Controls (steps, 2), m, that move a point from ``start`` along ``points`` at
    up to ``u_max`` per axis and step, then hold still."""
    controls, here, target = [], np.asarray(start, float), 1
    for _ in range(steps):
        u = np.zeros(2)
        while target < len(points):
            delta = points[target] - here
            if np.max(np.abs(delta)) > 1e-12:
                u = np.clip(delta, -u_max, u_max)
                break
            target += 1
        here = here + u
        controls.append(u)
    return np.array(controls)


def heuristic_controls(params, q0, goal, horizon: int) -> np.ndarray:
    """Controls (N, 2), m, of the heuristic push (the shooting planners' initial guess)."""
    return follow(waypoints(params, q0, goal), q0[:2], float(params.u_max), horizon)


def heuristic_guess(params, q0, goal, horizon: int, sigma_bound: float):
    """(states (N+1, nq), controls (N, 2) m, sigma (N, n_rows)) of the heuristic push at ``params.rho``."""
    controls = heuristic_controls(params, q0, goal, horizon)
    run = rollout(params, q0, controls)
    return run.states, controls, sigma_of_forces(params.rho, run.forces, sigma_bound)


def sigma_of_forces(rho: float, forces, sigma_bound: float) -> np.ndarray:
    """sigma = ln(sqrt(rho) / lambda), clipped to the planner's bound."""
    lam = np.maximum(np.asarray(forces, float), 1e-300)
    return np.clip(np.log(math.sqrt(rho) / lam), -sigma_bound, sigma_bound)


def zero_guess(params, q0, horizon: int):
    """The naive guess: stay at ``q0``, zero controls, sigma = 0."""
    return np.tile(np.asarray(q0, float), (horizon + 1, 1)), np.zeros((horizon, 2)), np.zeros((horizon, params.n_rows))
