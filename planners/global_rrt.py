"""Global planning through contact: an RRT over the block's pose on the smoothed step, tracked
by iLQR MPC (after Pang et al., "Global planning for contact-rich manipulation via local
smoothing of quasi-dynamic contact models", T-RO 2023).

The tree's nodes are configurations q (5,) reached by rolling the env's own step (at the
env's rho) from the start, each with its solver warm start.  One extension:

1. sample a block pose s = (x, y, theta): the goal with probability ``goal_bias``; with
   ``approach_bias`` a pose on the goal's approach, the goal moved up to ``approach_length``
   along the direction in which its clearance from the world grows (``approach``: out of
   a pocket, away from a wall), so that narrow passages at the goal are entered straight;
   else uniform over the poses free of the world;
2. nearest node by the smoothed-Jacobian metric: with B (3, 2) the derivative of the block's
   next pose with respect to the pusher's command at ``rho_smooth`` (scaled coordinates
   z = (x / L, y / L, sqrt(w_angle) theta), command in units of u_max),
   d(node, s) = e' (B B' + eps I)^-1 e,  e = z(s) - z(node): cheap along the directions the
   node's contact can push the block, dear across them;
3. ``extend_steps`` steps towards s, each the damped least-squares command of the step's
   linearisation at ``rho_smooth``, min |S (c + B u - s)|^2 + damping |u / u_max|^2, cut to
   |u_i| <= u_max (a trust region), executed by the true step.

With probability ``contact_prob`` an extension starts with contact sampling instead:
``contacts`` pusher placements on the block's
outline (the pusher's radius and 2 mm off a uniform point of its perimeter, clear of the
obstacles and inside the pusher's bound), at a node drawn from the ``neighbours`` nearest s in
the plain scaled distance, are scored by the metric at that placement, the
best one is reached around the block (``route``) and the extension pushes from it.  The
search stops when a step covers the goal to the env's success threshold, or after
``extensions`` extensions (or ``search_time_s``).  With ``local_steps`` the local MPC goes
first (``local_rollout``: the tracking iLQR's receding-horizon MPC, simulated on the true step
from the start): where it reaches the goal its path is the answer and ``GlobalController``
plays on as that MPC; where it stalls, the RRT runs as without it.  ``GlobalController`` then tracks the
path to that node (or to the node nearest the goal) with iLQR: every ``replan_every``
steps the goal is the path's pose ``horizon`` steps ahead (the task's goal at the end),
warm-started with the path's own commands.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import time
from functools import lru_cache
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
from shapely.geometry import Point

from logpush_env.coverage import coverage, outline
from logpush_env.env import LogPushEnv
from logpush_env.hard_tasks import TOUCH, block_shape, world_shapes

from .checks import check_int, check_number
from .controller import Plan, RecedingHorizonController
from .ilqr import ILQROptions, dynamics, receding_plan, solve
from .initial_guess import ARC_STEP, CLEARANCE, follow, heuristic_controls
from .options import updated
from .plan import task_goal

CONTACT_GAP = 2e-3  # m: a sampled pusher placement's gap to the block's outline
SAMPLE_TRIES = 100  # uniform draws per free pose sample
LOCAL_REPLAN = 10  # steps of each plan the simulated local MPC plays (the iLQR controller's default)
LOCAL_STALL = 60  # steps: the simulated local MPC stops when they bring the block no nearer the goal
STALL_GAIN = 0.05  # by this share of its best squared scaled distance before
SIMULATED_STEPS = 1000  # the most steps of an attempt simulated in an env without a time limit


@dataclasses.dataclass(frozen=True)
class GlobalOptions(ILQROptions):
    """Options of ``search`` and ``GlobalController``: the search's, then the tracking iLQR's
    (``ILQROptions``' fields, with the same cost weights, which also scale the metric).

    rho_smooth: N m, the rho of the linearisations (extension and metric).  extensions: the
    search's budget of extensions.  search_time_s: s, a cap on its wall time (None: none).
    extend_steps: steps per extension.  route_steps: most steps of a contact move.
    goal_bias, approach_bias, contact_prob: probabilities of sampling the goal, a pose on its
    approach (up to ``approach_length`` m from it) and of contact sampling.
    contacts: pusher placements scored per contact sample, at a node drawn from the
    ``neighbours`` nearest the sample.  entry: m; when > 0 and the goal has an approach
    (``approach``), the controller goes through the entry pose, the goal moved ``entry`` along
    its approach: the search aims at it, and the tracking ends there (within ``entry_tolerance``
    m and rad) before the last push to the goal.  metric_eps: eps of the metric
    (scaled units).  damping: of the extension's least squares.  max_path_steps: nodes
    this many steps from the start are not extended.  region: m, the sampled block
    positions' half width.  local_steps: steps of the tracking iLQR's own MPC simulated from the
    start on the true step first (``local_rollout``; its path is the answer where it reaches,
    else the RRT runs; 0: no local MPC first).  attempts: with more than 1, the controller
    simulates its episodes on a copy of the env before acting, the search's seed raised by one
    each time (the local MPC in the first only), and plays the first that succeeds (else the
    one of highest final coverage).  seed: of the sampling.
    """

    rho_smooth: float = 1e-3
    extensions: int = 1000
    search_time_s: Optional[float] = None
    extend_steps: int = 10
    route_steps: int = 48
    goal_bias: float = 0.2
    approach_bias: float = 0.2
    approach_length: float = 0.15
    contact_prob: float = 0.3
    contacts: int = 8
    neighbours: int = 1
    metric_eps: float = 1e-3
    damping: float = 1e-6
    max_path_steps: int = 240
    depth_weight: float = 3.0
    handoff: Optional[float] = 0.8
    entry: float = 0.0
    entry_tolerance: tuple = (0.005, 0.03)
    region: float = 0.3
    local_steps: int = 240
    attempts: int = 6
    seed: int = 0

    def __post_init__(self):
        for name in ("extensions", "extend_steps", "route_steps", "contacts", "neighbours", "max_path_steps", "attempts"):
            check_int(name, getattr(self, name))
        check_int("seed", self.seed, 0)
        check_int("local_steps", self.local_steps, 0)
        for name in ("rho_smooth", "metric_eps", "damping", "region", "approach_length"):
            check_number(name, getattr(self, name))
        check_number("depth_weight", self.depth_weight, strict=False)
        check_number("handoff", self.handoff, allow_none=True)
        if self.handoff is not None and self.handoff > 1:
            raise ValueError(f"handoff must be a coverage in (0, 1] or None, got {self.handoff!r}")
        check_number("search_time_s", self.search_time_s, allow_none=True)
        check_number("entry", self.entry, strict=False)
        if len(self.entry_tolerance) != 2:
            raise ValueError(f"entry_tolerance must be (m, rad), got {self.entry_tolerance!r}")
        for value in self.entry_tolerance:
            check_number("entry_tolerance", value)
        for name in ("goal_bias", "approach_bias", "contact_prob"):
            value = getattr(self, name)
            check_number(name, value, strict=False)
            if value > 1:
                raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
        if self.goal_bias + self.approach_bias > 1:
            raise ValueError(f"goal_bias + approach_bias must be at most 1, got {self.goal_bias} + {self.approach_bias}")
        super().__post_init__()

    def replace(self, **changes) -> "GlobalOptions":
        """A copy with some options changed (validated again)."""
        return updated(GlobalOptions, self, "global planner", **changes)


# --- the smoothed linearisation and the extension (JAX) ---------------------------------
def scale(options: GlobalOptions) -> np.ndarray:
    """The metric's scaling S (3,) of a pose difference (x, y in m, theta in rad)."""
    position = math.sqrt(options.w_position) / options.length_scale
    return np.array([position, position, math.sqrt(max(options.w_angle, 1e-12))])


def wrapped(e):
    """A pose difference (..., 3) with its angle wrapped to [-pi, pi)."""
    return e.at[..., 2].set(jnp.mod(e[..., 2] + jnp.pi, 2 * jnp.pi) - jnp.pi)


def linearise(ps, q, sigma):
    """The block's pose after a zero command (3,) and its Jacobian B (3, 2) per m of command,
    on the model ``ps`` (at rho_smooth)."""
    pose = lambda u: dynamics(ps, q, u, sigma)[0][2:]
    zero = jnp.zeros(2)
    return pose(zero), jax.jacfwd(pose)(zero)


def metric(ps, q, sigma, S, eps):
    """(B B' + eps I)^-1 (3, 3) at ``q``, B in scaled units per u_max of command."""
    B = S[:, None] * linearise(ps, q, sigma)[1] * ps.u_max
    return jnp.linalg.inv(B @ B.T + eps * jnp.eye(3))


def edge(ps, pt, q, sigma, moves, used, target, goal, S, damping, steps: int):
    """One edge from ``q``: the first ``used`` of ``moves`` (M, 2) m, then ``steps`` extension
    steps towards ``target`` (3,), all on the true model ``pt``.  Returns states (M + steps,
    5) and warm starts after each step, the commands (M + steps, 2) m and the coverage of
    ``goal`` after each step (the first ``used + steps`` rows; the rest repeat the start)."""

    def command(q, sigma):
        c, B = linearise(ps, q, sigma)
        Bs, e = S[:, None] * B, S * wrapped(target - c)
        u = jnp.linalg.solve(Bs.T @ Bs + damping / pt.u_max**2 * jnp.eye(2), Bs.T @ e)
        return u * jnp.minimum(1.0, pt.u_max / (jnp.max(jnp.abs(u)) + 1e-12))

    def body(j, carry):
        q, sigma, states, sigmas, controls = carry
        u = jax.lax.cond(j < used, lambda: moves[j], lambda: command(q, sigma))
        q, sigma = dynamics(pt, q, u, sigma)
        return q, sigma, states.at[j].set(q), sigmas.at[j].set(sigma), controls.at[j].set(u)

    n = moves.shape[0] + steps
    init = (q, sigma, jnp.tile(q, (n, 1)), jnp.tile(sigma, (n, 1)), jnp.zeros((n, 2)))
    _, _, states, sigmas, controls = jax.lax.fori_loop(0, used + steps, body, init)
    cover = jax.vmap(lambda x: coverage(pt.boxes, x[2:], goal))(states)
    return states, sigmas, controls, cover


@lru_cache(maxsize=8)
def compiled(steps: int):
    """``edge`` jitted for ``steps`` extension steps, and ``metric`` vmapped over configurations."""
    return jax.jit(lambda *a: edge(*a, steps=steps)), jax.jit(jax.vmap(metric, in_axes=(None, 0, None, None, None)))


@lru_cache(maxsize=1)
def executed():
    """Jitted: ``controls`` (n, 2) m played from ``q`` with warm start ``sigma`` on the true
    model; the states (n, 5), the warm start after the last step and each state's coverage."""

    def run(pt, q, sigma, controls, goal):
        def body(carry, u):
            carry = dynamics(pt, carry[0], u, carry[1])
            return carry, carry[0]

        (_, sigma), states = jax.lax.scan(body, (q, sigma), controls)
        return states, sigma, jax.vmap(lambda x: coverage(pt.boxes, x[2:], goal))(states)

    return jax.jit(run)


def scaled_error(diff, S) -> np.ndarray:
    """A pose difference (..., 3) (m, m, rad) with its angle wrapped to [-pi, pi), times the
    metric's scaling ``S`` (3,)."""
    diff = np.array(diff, float)
    diff[..., 2] = (diff[..., 2] + math.pi) % (2 * math.pi) - math.pi
    return diff * np.asarray(S)


def local_rollout(params, q0, goal, options: GlobalOptions, threshold: float):
    """The tracking iLQR's own MPC (``ilqr.receding_plan``, re-planned every ``LOCAL_REPLAN``
    steps) from ``q0`` (5,) to ``goal`` (3,), simulated on the true model ``params``, for at
    most ``options.local_steps`` steps; it stops once a step covers the goal to
    ``threshold``, or when in ``LOCAL_STALL`` steps the block's squared scaled distance to the
    goal has not fallen below ``1 - STALL_GAIN`` of its best before.
    Returns states (T, 5) after each step, controls (T, 2) m and coverages (T,)."""
    run, S = executed(), scale(options)
    q, sigma, tail = np.asarray(q0, float), np.zeros(params.n_rows), None
    states, controls, cover, distance = [], [], [], []
    while len(controls) < options.local_steps:
        plan = receding_plan(params, q, goal, tail, options, params.rho)
        n = min(LOCAL_REPLAN, options.local_steps - len(controls))
        xs, sigma, cs = (np.asarray(a) for a in run(params, jnp.asarray(q), jnp.asarray(sigma),
                                                       jnp.asarray(plan.controls[:n]), jnp.asarray(goal)))
        states.extend(xs), controls.extend(plan.controls[:n]), cover.extend(cs)
        distance.extend(np.sum(scaled_error(np.asarray(goal) - xs[:, 2:], S) ** 2, axis=1))
        q, tail = xs[-1], plan.controls[n:]
        stalled = (len(distance) > LOCAL_STALL
                   and min(distance[-LOCAL_STALL:]) > (1 - STALL_GAIN) * min(distance[:-LOCAL_STALL]))
        if max(cs) >= threshold or stalled:
            break
    return np.array(states), np.array(controls), np.array(cover)


# --- contact sampling (numpy, shapely) ------------------------------------------------
def placements(params, pose, rng, count: int) -> np.ndarray:
    """Up to ``count`` pusher centres (n, 2), m, ``CONTACT_GAP`` off uniform points of the
    block's outline at ``pose``, clear of the block, the obstacles and the pusher's bound."""
    corners = outline(params.boxes)
    edges = np.roll(corners, -1, axis=0) - corners
    lengths = np.linalg.norm(edges, axis=1)
    chosen = rng.choice(len(corners), size=4 * count, p=lengths / lengths.sum())
    along = rng.random(4 * count)[:, None]
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1) / lengths[:, None]  # outward (counterclockwise outline)
    local = corners[chosen] + along * edges[chosen] + (params.pusher_radius + CONTACT_GAP) * normals[chosen]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    points = local @ np.array([[c, s], [-s, c]]) + pose[:2]
    block = block_shape(params, pose)
    obstacles = [shape for _, shape, holds_pusher in world_shapes(params) if holds_pusher]
    free = [p for p in points if np.max(np.abs(p)) <= params.pusher_bound
            and Point(p).distance(block) > params.pusher_radius + 0.5 * CONTACT_GAP
            and all(Point(p).distance(o) > params.pusher_radius + TOUCH for o in obstacles)]
    return np.array(free[:count]).reshape(-1, 2)


def route(params, pose, start, target) -> np.ndarray:
    """Pusher waypoints (n, 2), m, from ``start`` to ``target`` around the block at ``pose``:
    out to the circle that clears it, along it the shorter way, then in to ``target``."""
    centre = np.asarray(pose[:2], float)
    radius = float(np.max(np.linalg.norm(outline(params.boxes), axis=1))) + params.pusher_radius + CLEARANCE
    rel = np.asarray(start, float) - centre
    a0, a1 = math.atan2(rel[1], rel[0]), math.atan2(target[1] - centre[1], target[0] - centre[0])
    turn = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
    arc = np.linspace(a0, a0 + turn, max(2, int(abs(turn) / ARC_STEP) + 1))
    circle = centre + max(radius, float(np.linalg.norm(rel))) * np.stack([np.cos(arc), np.sin(arc)], axis=1)
    points = np.vstack([start, circle, target])
    return np.clip(points, -params.pusher_bound, params.pusher_bound)


def free_pose(params, rng, region: float) -> np.ndarray:
    """A block pose (3,) uniform over |x|, |y| <= ``region`` and all angles, free of the world
    (the last draw when none of ``SAMPLE_TRIES`` is)."""
    shapes = [shape for _, shape, _ in world_shapes(params)]
    for _ in range(SAMPLE_TRIES):
        pose = np.array([*rng.uniform(-region, region, 2), rng.uniform(-math.pi, math.pi)])
        if not any(block_shape(params, pose).intersects(s) for s in shapes):
            break
    return pose


def approach(params, goal, cap: float = 0.05, delta: float = 0.01) -> np.ndarray:
    """The unit direction (2,) in which the goal block's clearance from the world grows: the
    central-difference gradient (``delta`` m) of the sum over the world's shapes of its
    distance to each, capped at ``cap`` m; zeros without a world or a gradient."""
    shapes = [shape for _, shape, _ in world_shapes(params)]

    def clearance(shift):
        block = block_shape(params, np.asarray(goal, float) + np.array([*shift, 0.0]))
        return sum(min(block.distance(shape), cap) for shape in shapes)

    grad = np.array([clearance(delta * e) - clearance(-delta * e) for e in np.eye(2)])
    norm = np.linalg.norm(grad)
    return grad / norm if norm > 1e-9 else np.zeros(2)


def entry_pose(params, goal, distance: float) -> Optional[np.ndarray]:
    """The goal (3,) moved ``distance`` m along its approach (``approach``); None when
    ``distance`` is 0 or the goal has no approach (no world near it)."""
    out = approach(params, goal)
    if not distance or not np.any(out):
        return None
    return np.asarray(goal, float) + np.array([*(distance * out), 0.0])


# --- the search ---------------------------------------------------------------------------
class SearchResult(NamedTuple):
    """The path from the start to the node that reached the goal (``solved``) or, else, to
    the node nearest it: states (T+1, 5), controls (T, 2) m; coverage of the goal at its
    end; nodes of the tree; extensions made; wall_time_s of the search; local: the path is
    the local MPC's (``local_rollout``), with no tree."""

    states: np.ndarray
    controls: np.ndarray
    solved: bool
    coverage: float
    nodes: int
    extensions: int
    wall_time_s: float
    local: bool = False


def search(params, q0, goal, options: GlobalOptions, threshold: float = 0.95) -> SearchResult:
    """The RRT from ``q0`` (5,) to ``goal`` (x, y, theta) on ``params`` (its rho: the true
    step's; the linearisations at ``options.rho_smooth``), until a step covers the goal to
    ``threshold`` (the env's success threshold), or to ``options.handoff`` when that is lower;
    with ``options.local_steps`` > 0, ``local_rollout``'s path instead where it reaches that
    coverage; the module docstring describes one extension."""
    tic = time.perf_counter()
    threshold = min(threshold, options.handoff or threshold)
    if options.local_steps:  # the local MPC first: where it reaches, its path is the answer
        states, controls, cover = local_rollout(params, q0, goal, options, threshold)
        reached = np.flatnonzero(cover >= threshold)
        if len(reached):
            last = int(reached[0]) + 1
            return SearchResult(np.vstack([np.asarray(q0, float)[None], states[:last]]), controls[:last], True,
                                float(cover[last - 1]), 1, 0, time.perf_counter() - tic, local=True)
    rng = np.random.default_rng(options.seed)
    extend_fn, placement_fn = compiled(options.extend_steps)
    ps = params.replace(rho=options.rho_smooth)
    S, eps, damping = jnp.asarray(scale(options)), options.metric_eps, options.damping
    goal_j = jnp.asarray(goal, jnp.float64)
    q0 = np.asarray(q0, float)
    sigma0 = np.zeros(params.n_rows)
    nodes_q, nodes_sigma, parent, edges = [q0], [sigma0], [-1], [(np.zeros((0, 5)), np.zeros((0, 2)))]
    depth = [0]

    def metrics_at(configurations, sigma):  # padded to ``contacts`` rows: one compile
        padded = np.vstack([configurations, np.repeat(configurations[:1], options.contacts - len(configurations), 0)])
        return np.asarray(placement_fn(ps, jnp.asarray(padded), jnp.asarray(sigma), S, eps))[: len(configurations)]

    metrics = [metrics_at(q0[None], sigma0)[0]]
    no_moves = np.zeros((options.route_steps, 2))
    out = np.array([*approach(params, goal), 0.0])

    scaled = lambda diff: scaled_error(diff, S)
    best, best_distance, solved, made = 0, float(np.sum(scaled(np.asarray(goal) - q0[2:]) ** 2)), False, 0
    while made < options.extensions and not solved:
        if options.search_time_s is not None and time.perf_counter() - tic > options.search_time_s:
            break
        made += 1
        draw = rng.random()
        if draw < options.goal_bias:
            target = np.asarray(goal, float)
        elif draw < options.goal_bias + options.approach_bias:
            target = np.asarray(goal, float) + rng.uniform(0.0, options.approach_length) * out
        else:
            target = free_pose(params, rng, options.region)
        open_nodes = np.flatnonzero(np.asarray(depth) < options.max_path_steps)
        e = scaled(target - np.array([nodes_q[i][2:] for i in open_nodes]))
        moves, used = no_moves, 0
        longer = 1.0 + options.depth_weight * np.asarray(depth)[open_nodes] / options.max_path_steps
        if rng.random() < options.contact_prob:
            nearest = np.argsort(np.sum(e * e, axis=1) * longer)[: options.neighbours]
            i = int(open_nodes[rng.choice(nearest)])
            q = nodes_q[i]
            pushers = placements(params, q[2:], rng, options.contacts)
            if len(pushers):
                candidates = np.hstack([pushers, np.repeat(q[None, 2:], len(pushers), 0)])
                m = metrics_at(candidates, nodes_sigma[i])
                d = scaled(target - q[2:])
                pick = pushers[int(np.argmin(np.einsum("i,nij,j->n", d, m, d)))]
                moves = follow(route(params, q[2:], q[:2], pick), q[:2], float(params.u_max), options.route_steps)
                used = int(np.max(np.flatnonzero(np.any(moves != 0, axis=1)), initial=-1)) + 1
        else:
            m = np.array([metrics[i] for i in open_nodes])
            i = int(open_nodes[np.argmin(np.einsum("ni,nij,nj->n", e, m, e) * longer)])
        states, sigmas, controls, cover = (np.asarray(a)[: used + options.extend_steps] for a in extend_fn(
            ps, params, jnp.asarray(nodes_q[i]), jnp.asarray(nodes_sigma[i]), jnp.asarray(moves), used,
            jnp.asarray(target), goal_j, S, damping))
        reached = np.flatnonzero(cover >= threshold)
        if len(reached):
            solved, last = True, int(reached[0]) + 1
            states, sigmas, controls = states[:last], sigmas[:last], controls[:last]
        nodes_q.append(states[-1])
        nodes_sigma.append(sigmas[-1])
        parent.append(i)
        edges.append((states, controls))
        depth.append(depth[i] + len(controls))
        metrics.append(metrics_at(states[-1:], sigmas[-1])[0])
        distance = float(np.sum(scaled(np.asarray(goal) - states[-1, 2:]) ** 2))
        if solved or distance < best_distance:
            best, best_distance = len(nodes_q) - 1, distance
    path_states, path_controls, node = [], [], best
    while node > 0:
        path_states.insert(0, edges[node][0])
        path_controls.insert(0, edges[node][1])
        node = parent[node]
    states = np.vstack([q0[None]] + path_states)
    controls = np.vstack(path_controls) if path_controls else np.zeros((0, 2))
    final = float(coverage(params.boxes, jnp.asarray(states[-1, 2:]), goal_j))
    return SearchResult(states, controls, solved, final, len(nodes_q), made, time.perf_counter() - tic)


# --- tracking -------------------------------------------------------------------------------
class GlobalController(RecedingHorizonController):
    """The global planner as a controller: at an episode's first step, ``search`` from the
    env's state to its goal (the true step at ``final_rho``, default the env's rho); then
    receding-horizon iLQR through the path's poses: every ``replan_every`` steps, from the env's
    state, to the path's pose ``horizon`` steps ahead of the steps taken (the goal once the
    path ends), from two starts, the path's own commands (the heuristic push once it has
    ended) and the last plan shifted; the plan of lower cost is kept.  Where the search's path is
    the local MPC's (``SearchResult.local``), the controller is that MPC (``ilqr.receding_plan``,
    as ``ILQRController``), so that the episode retraces the path (exactly with ``replan_every``
    = ``LOCAL_REPLAN``, the default).  With ``entry`` > 0 the
    search aims at the entry pose (``entry_pose``), and after the path the tracking goes there
    first, then to the goal.  With ``attempts`` > 1 the episode is first simulated on copies of
    the env (``_attempt``) and the chosen attempt's actions are played.  ``search_result``: the
    episode's search (of the chosen attempt); ``attempts_made``; ``planning_time_s`` includes
    the search's time and every attempt's."""

    def __init__(self, env, replan_every: int = 10, options: Optional[GlobalOptions] = None, **changes):
        self.options = updated(GlobalOptions, options, "global planner", **changes)
        if self.options.attempts > 1 and not isinstance(env.unwrapped, LogPushEnv):
            raise ValueError(f"attempts={self.options.attempts} simulates the env itself, so it needs one of "
                             f"LogPush's own envs (whose step is the planner's model), got {type(env.unwrapped).__name__}")
        super().__init__(env, replan_every)

    def reset(self) -> None:
        super().reset()
        self.search_result: Optional[SearchResult] = None
        self._entry: Optional[np.ndarray] = None
        self._replay: Optional[np.ndarray] = None
        self.attempts_made = 0

    @property
    def planning_time_s(self) -> float:
        """Wall time of this episode's search and plans, s."""
        return super().planning_time_s + (self.search_result.wall_time_s if self.search_result else 0.0)

    def _attempt(self, k: int):
        """Attempt ``k`` simulated on a copy of the env from its state, to its end (its time
        limit, or ``SIMULATED_STEPS``): (actions (T, 2), success, final coverage, its controller)."""
        sim = copy.deepcopy(self.env)
        changes = dict(attempts=1, seed=self.options.seed + k, **({"local_steps": 0} if k else {}))
        inner = GlobalController(sim, self.replan_every, self.options.replace(**changes))
        actions, info = [], {}
        for _ in range(SIMULATED_STEPS):
            actions.append(inner.act())
            _, _, terminated, truncated, info = sim.step(actions[-1])
            if terminated or truncated:
                break
        return np.array(actions), bool(info.get("is_success", False)), float(info.get("coverage", 0.0)), inner

    def _replayed(self) -> Plan:
        """The next ``replan_every`` actions of the chosen attempt (zeros once they run out); the
        first carries the time of every attempt but the chosen one's search."""
        wall = 0.0
        if self._replay is None:
            tic, chosen = time.perf_counter(), None
            for k in range(self.options.attempts):
                tried = self._attempt(k)
                self.attempts_made = k + 1
                if chosen is None or tried[1:3] > chosen[1:3]:
                    chosen = tried
                if tried[1]:
                    break
            self._replay, self.search_result = chosen[0], chosen[3].search_result
            wall = time.perf_counter() - tic - self.search_result.wall_time_s
        actions = self._replay[self._steps : self._steps + self.replan_every]
        actions = actions if len(actions) else np.zeros((1, 2))
        return Plan(actions, actions * float(self.env.unwrapped.params.u_max), 0.0, wall)

    def _replan(self) -> Plan:
        if self.options.attempts > 1:
            return self._replayed()
        base = self.env.unwrapped
        q, horizon, rho = base.q, self.options.horizon, self.options.final_rho or base.rho
        params = base.params.replace(rho=rho)
        if self.search_result is None:
            goal = task_goal(self.env, q)
            self._entry = entry_pose(params, goal, self.options.entry)
            self.search_result = search(params, q, goal if self._entry is None else self._entry, self.options,
                                        base.config.success_threshold)
        path, k = self.search_result, self._steps
        if path.local:
            tail = None if self._plan is None else self._plan.controls[self._index :]
            return receding_plan(params, q, self._after_path(q), tail, self.options, rho)
        ahead = k + horizon
        goal = path.states[ahead, 2:] if ahead < len(path.controls) else self._after_path(q)
        zeros = np.zeros((horizon, 2))
        guess = (np.vstack([path.controls[k:], zeros])[:horizon] if k < len(path.controls)
                 else heuristic_controls(params, q, goal, horizon))
        tail = zeros if self._plan is None else np.vstack([self._plan.controls[self._index:], zeros])[:horizon]
        result = solve(params, np.repeat(q[None], 2, 0), np.repeat(goal[None], 2, 0), np.array([guess, tail]),
                       self.options, final_rho=rho)
        best = int(np.argmin(result.cost))
        return Plan(result.actions[best], result.controls[best], float(result.cost[best]), result.wall_time_s)

    def _after_path(self, q) -> np.ndarray:
        """The goal once the path has ended: the entry pose until the block is within
        ``entry_tolerance`` of it (once), then the task's goal."""
        if self._entry is not None:
            error = q[2:] - self._entry
            angle = abs((error[2] + math.pi) % (2 * math.pi) - math.pi)
            if np.linalg.norm(error[:2]) <= self.options.entry_tolerance[0] and angle <= self.options.entry_tolerance[1]:
                self._entry = None
        return task_goal(self.env, q) if self._entry is None else self._entry
