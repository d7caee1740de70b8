"""The environment as pure JAX functions (gymnax style): task sampling, one fused
step (physics, observation, reward, coverage), shared by the Gymnasium env and the
batched vector env.  Units: m, rad, N.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .coverage import coverage
from .dynamics import constraint_rows, problem_data
from .dynamics import step as physics_step
from .ops import JAX_OPS
from .params import GOAL_ANGLE, ModelParams

REWARD_TYPES = ("progress", "dense", "coverage")  # the first is the default
LENGTH_SCALE = 0.1  # m, the dense reward's position scale
SUCCESS_BONUS = 10.0
APPROACH_WEIGHT = 0.2
PUSHER_SPAWN = 0.8  # pusher spawns within this fraction of the workspace half width
BLOCK_SPAWN = 0.575  # block centre likewise (gym-pusht: 100-400 px of 512 px)
GOAL_SPAWN = 0.5  # random goals likewise
SPAWN_CLEARANCE = 0.005  # m, minimum gap between pusher and block at reset
_CANDIDATES = 16


class Config(NamedTuple):
    """Static choices of an env (hashable, so jit specialises on them)."""

    reward_type: str = "progress"
    random_goal: bool = False
    success_threshold: float = 0.95


def check_success_threshold(value) -> float:
    """``value`` as a float in (0, 1] (the coverage that ends an episode), or a ValueError naming it."""
    if not 0 < float(value) <= 1:
        raise ValueError(f"success_threshold must be in (0, 1], got {value!r}")
    return float(value)


class State(NamedTuple):
    """q (nq,), sigma (n_rows,) the solver's warm start, goal (3,) = (x, y, theta)."""

    q: jax.Array
    sigma: jax.Array
    goal: jax.Array


def default_goal(params: ModelParams) -> jax.Array:
    """The standard goal: the workspace centre at 45 degrees (the fixed angle without rotation)."""
    return jnp.array([0.0, 0.0, GOAL_ANGLE if params.rotation else params.fixed_angle])


def block_pose(params: ModelParams, q) -> jax.Array:
    """(x, y, theta) of the block."""
    theta = q[4] if params.rotation else jnp.asarray(params.fixed_angle, q.dtype)
    return jnp.stack([q[2], q[3], theta])


def min_gap(params: ModelParams, q):
    """Smallest signed distance between pusher and block, m."""
    phi, _ = constraint_rows(JAX_OPS, params, [q[i] for i in range(params.nq)])
    return jnp.min(jnp.stack(phi))


def sample_task(params: ModelParams, key, random_goal: bool):
    """A start q and goal like gym-pusht's: block anywhere in the middle of the
    workspace at any angle, pusher anywhere but not touching the block."""
    k_block, k_angle, k_pusher, k_goal, k_goal_angle = jax.random.split(key, 5)
    w = params.workspace
    block = jax.random.uniform(k_block, (2,), minval=-BLOCK_SPAWN * w, maxval=BLOCK_SPAWN * w)
    angle = jax.random.uniform(k_angle, (1,), minval=-math.pi, maxval=math.pi)
    pushers = jax.random.uniform(k_pusher, (_CANDIDATES, 2), minval=-PUSHER_SPAWN * w, maxval=PUSHER_SPAWN * w)
    tail = [block, angle] if params.rotation else [block]
    candidates = jax.vmap(lambda p: jnp.concatenate([p] + tail))(pushers)
    gaps = jax.vmap(lambda q: min_gap(params, q))(candidates)
    q = candidates[jnp.argmax(gaps > SPAWN_CLEARANCE)]  # first clear candidate
    goal = default_goal(params)
    if random_goal:
        xy = jax.random.uniform(k_goal, (2,), minval=-GOAL_SPAWN * w, maxval=GOAL_SPAWN * w)
        theta = jax.random.uniform(k_goal_angle, (1,), minval=-math.pi, maxval=math.pi)
        goal = jnp.concatenate([xy, theta if params.rotation else goal[2:]])
    return q, goal


def reset_state(params: ModelParams, q, goal) -> State:
    """The state at the start of an episode (cold solver)."""
    return State(q=jnp.asarray(q, jnp.float64), sigma=jnp.zeros(params.n_rows), goal=jnp.asarray(goal, jnp.float64))


def observe(params: ModelParams, config: Config, state: State) -> jax.Array:
    """The ``state`` observation: pusher (x, y), block (x, y[, cos, sin]) and, with
    random goals, the goal (x, y[, cos, sin]).  float32, m."""
    q, goal = state.q, state.goal
    parts = [q[:4]]
    if params.rotation:
        parts.append(jnp.stack([jnp.cos(q[4]), jnp.sin(q[4])]))
    if config.random_goal:
        parts.append(goal[:2])
        if params.rotation:
            parts.append(jnp.stack([jnp.cos(goal[2]), jnp.sin(goal[2])]))
    return jnp.concatenate(parts).astype(jnp.float32)


def pose_errors(params: ModelParams, state: State):
    """Position error (m) and angle error (rad, in [0, pi]) of the block to the goal."""
    pose = block_pose(params, state.q)
    diff = pose[2] - state.goal[2]
    return jnp.linalg.norm(pose[:2] - state.goal[:2]), jnp.abs(jnp.arctan2(jnp.sin(diff), jnp.cos(diff)))


def task_metrics(params: ModelParams, config: Config, state: State):
    """Coverage, position error (m), angle error (rad, in [0, pi]) and success."""
    cover = coverage(params.boxes, block_pose(params, state.q), state.goal)
    pos_error, angle_error = pose_errors(params, state)
    return cover, pos_error, angle_error, cover >= config.success_threshold


def distance_to_go(params: ModelParams, state: State):
    """pos_error/0.1 m + angle_error/pi + 0.2 * (pusher-block gap)/0.1 m: what the dense
    rewards shrink (dimensionless)."""
    pos_error, angle_error = pose_errors(params, state)
    approach = jnp.maximum(min_gap(params, state.q), 0.0)
    return pos_error / LENGTH_SCALE + angle_error / math.pi + APPROACH_WEIGHT * approach / LENGTH_SCALE


def reward(params: ModelParams, config: Config, prev: State, state: State, metrics):
    """The reward of the step from ``prev`` to ``state``.

    ``dense``: -distance_to_go(state), plus 10 on success.  ``progress``: the decrease
    of distance_to_go over the step (potential-based shaping, so staying still earns
    nothing and the best policies are those of the sparse task), plus 10 on success.
    ``coverage``: gym-pusht's clip(coverage / threshold, 0, 1)."""
    cover, _, _, success = metrics
    if config.reward_type == "coverage":
        return jnp.clip(cover / config.success_threshold, 0.0, 1.0)
    if config.reward_type == "progress":
        return distance_to_go(params, prev) - distance_to_go(params, state) + SUCCESS_BONUS * success
    return -distance_to_go(params, state) + SUCCESS_BONUS * success


def command(params: ModelParams, q, action):
    """Action in [-1, 1]^2 (clipped) to the pusher displacement u (m), keeping the
    commanded pusher position inside the workspace."""
    u = jnp.clip(action, -1.0, 1.0) * params.u_max
    return jnp.clip(q[:2] + u, -params.pusher_bound, params.pusher_bound) - q[:2]


def contact_forces(params: ModelParams, q, u, lam):
    """Force of each pusher-block pair on the block (n_pairs, 2), N, world frame, for the step
    from ``q`` with command ``u`` whose row forces are ``lam`` (the walls' and obstacles' rows
    come after the pusher's and are left out)."""
    J = problem_data(params, q, u)[3]  # the step's own Jacobian (XLA computes it once)
    pusher_rows = params.n_pairs * (2 if params.friction else 1)
    per_row = J[:pusher_rows, 2:4] * lam[:pusher_rows, None]  # generalised force on the block position, per row
    per_pair = per_row.reshape(params.n_pairs, -1, 2).sum(axis=1)
    return per_pair


def substepped(params: ModelParams, q, u, sigma):
    """The physics of one env step: ``params.substeps`` solves, each moving the pusher
    ``u / substeps`` and linearising the contact at its own start.  Returns (q_next,
    sigma, contact forces on the block averaged over the solves (n_pairs, 2) N,
    iterations summed, the largest residual, converged in every solve)."""
    if params.substeps == 1:
        result = physics_step(params, q, u, sigma)
        return (result.q_next, result.sigma, contact_forces(params, q, u, result.lam), result.iterations,
                result.residual, result.converged)
    part = u / params.substeps

    def solve(carry, _):
        q, sigma = carry
        result = physics_step(params, q, part, sigma)
        forces = contact_forces(params, q, part, result.lam)
        return (result.q_next, result.sigma), (forces, result.iterations, result.residual, result.converged)

    (q, sigma), (forces, iterations, residual, converged) = jax.lax.scan(solve, (q, sigma), None,
                                                                           length=params.substeps)
    return q, sigma, forces.mean(axis=0), iterations.sum(), residual.max(), converged.all()


def env_step(params: ModelParams, config: Config, state: State, action):
    """One env step: (next state, observation, reward, terminated, info arrays)."""
    u = command(params, state.q, jnp.asarray(action, jnp.float64))
    q_next, sigma, forces, iterations, residual, converged = substepped(params, state.q, u, state.sigma)
    nxt = State(q=q_next, sigma=sigma, goal=state.goal)
    metrics = task_metrics(params, config, nxt)
    info = dict(
        coverage=metrics[0],
        pos_error=metrics[1],
        angle_error=metrics[2],
        is_success=metrics[3],
        contact_forces=forces,
        solver_iterations=iterations,
        solver_residual=residual,
        solver_converged=converged,
    )
    return nxt, observe(params, config, nxt), reward(params, config, state, nxt, metrics), metrics[3], info
