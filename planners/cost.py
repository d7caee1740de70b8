"""The one task cost of every planner (IPOPT, iLQR, MPPI).

For a plan of N steps with states q_0..q_N and controls u_0..u_{N-1} (m):

    J = 1/N sum_k [ state(q_{k+1}) + control(u_k) ] + w_terminal * tracking(q_N)

    tracking(q) = w_position |p_block - goal_xy|^2 / length_scale^2  (+ w_angle (theta - goal_theta)^2)
    state(q)    = tracking(q) + w_approach max(min gap, 0)^2 / length_scale^2
    control(u)  = w_control |u|^2 / u_max^2

Written against the ``ops`` math namespace (``logpush_env.ops``), so the same
functions build CasADi expressions for the transcription and JAX ones for the
shooting planners.  ``goal`` is (x, y, theta); its angle should be the copy nearest
the start (``plan.target_goal``).
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from logpush_env.dynamics import constraint_rows
from logpush_env.ops import JAX_OPS

from .checks import check_number


WEIGHT_NAMES = ("w_position", "w_angle", "w_control", "w_approach", "w_terminal", "length_scale")


@dataclasses.dataclass(frozen=True)
class CostWeights:
    """Weights of the task cost (see the module docstring); dimensionless except
    ``length_scale`` (m).  The defaults are the IPOPT planner's (``PlanOptions``); the
    shooting planners' options inherit these fields."""

    w_position: float = 1.0
    w_angle: float = 1.0
    w_control: float = 0.1
    w_approach: float = 0.0
    w_terminal: float = 100.0
    length_scale: float = 0.1

    def __post_init__(self):
        for name in WEIGHT_NAMES:
            check_number(name, getattr(self, name), strict=name == "length_scale")

    @property
    def weights(self) -> "CostWeights":
        """The weights alone, as a ``CostWeights`` (of a planner's options, which inherit them)."""
        return CostWeights(**{name: getattr(self, name) for name in WEIGHT_NAMES})




def tracking(params, weights: CostWeights, q, goal):
    """Goal tracking of the block at ``q`` (dimensionless)."""
    dx, dy = q[2] - goal[0], q[3] - goal[1]
    cost = weights.w_position * (dx * dx + dy * dy) / weights.length_scale**2
    if params.rotation:
        cost = cost + weights.w_angle * (q[4] - goal[2]) ** 2
    return cost


def state_cost(ops, params, weights: CostWeights, q, goal):
    """Running cost of a state: tracking, plus the pusher's approach to the block
    (the smallest pusher-block gap, when ``w_approach`` > 0)."""
    cost = tracking(params, weights, q, goal)
    if weights.w_approach > 0:
        phi, _ = constraint_rows(ops, params, [q[i] for i in range(params.nq)])
        gap = phi[0]
        for p in phi[1:]:
            gap = ops.minimum(gap, p)
        gap = ops.maximum(gap, 0.0)
        cost = cost + weights.w_approach * gap * gap / weights.length_scale**2
    return cost


def control_cost(params, weights: CostWeights, u):
    """Control effort of ``u`` (2,), m (dimensionless)."""
    return weights.w_control * (u[0] * u[0] + u[1] * u[1]) / params.u_max**2


def running_cost(ops, params, weights: CostWeights, q_next, u, goal):
    """The cost of one step: the state it reaches and its control (before the 1/N)."""
    return state_cost(ops, params, weights, q_next, goal) + control_cost(params, weights, u)


def terminal_cost(params, weights: CostWeights, q, goal):
    """The terminal cost at the last state."""
    return weights.w_terminal * tracking(params, weights, q, goal)


def trajectory_cost(params, weights: CostWeights, states, controls, goal):
    """J of a trajectory in JAX: states (N+1, nq), controls (N, 2) m, goal (3,)."""
    running = jax.vmap(lambda q, u: running_cost(JAX_OPS, params, weights, q, u, goal))(states[1:], controls)
    return jnp.mean(running) + terminal_cost(params, weights, states[-1], goal)
