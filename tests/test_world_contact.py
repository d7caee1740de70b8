"""Contact with the world (walls, disk and convex polygon obstacles) against physics: no
penetration at small rho (against shapely), the forces' directions and balance,
complementarity on every new row, Coulomb friction on a wall, gradients against finite
differences, and a block pushed into a corner that stops."""
import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import Point, Polygon
from shapely.geometry import box as shapely_box
from shapely.ops import unary_union

from logpush_env.dynamics import kkt_residual, problem_data, step, to_com
from logpush_env.geometry import NEAREST_WALLS
from logpush_env.gym_frame import WALLS_PX, points_to_gym
from logpush_env.ops import JAX_OPS, casadi_ops
from logpush_env.params import ModelParams, block_inertia, gym_arena_walls, preset

STEPS = 40
RHOS = (1e-6, 1e-5, 1e-4)
TOLERANCE = 1e-4  # m, the documented penetration bound (docs/physics.md)
CORNER = ((-1.0, 0.0, -0.2), (0.0, -1.0, -0.2))  # walls x <= 0.2 and y <= 0.2
DISK = (0.0, 0.12, 0.03)
TRIANGLE = ((0.1, -0.02), (0.2, -0.05), (0.17, 0.06))
SQUARE = ((0.0, 0.0, 0.05, 0.05),)
# a pushed T against a wall and both obstacles, or a rotating square box on a floor (y >= 0)
T_WORLD = preset("pusht", walls=((0.0, -1.0, -0.25),), disks=(DISK,), polygons=(TRIANGLE,))
T_CORNER = preset("pusht", walls=CORNER)
BOX_CORNER = preset("box", walls=CORNER)
SLIDER = ModelParams(boxes=SQUARE, rotation=True, friction=True, mu=0.5, inertia=block_inertia(SQUARE, 1.0),
                     walls=((0.0, 1.0, 0.0),))


def _scan(params, q0, u, sigma):
    """STEPS steps from q0 with the same command u (m): the states before each step and, per
    step, its result and problem_data (the KKT check's own matrices)."""
    def one(carry, _):
        q, sigma = carry
        r = step(params, q, u, sigma)
        return (r.q_next, r.sigma), (q, r, problem_data(params, q, u))

    return jax.lax.scan(one, (q0, sigma), None, length=STEPS)[1]


_ROLLOUT = jax.jit(_scan)


def rollout(params, q0, u):
    """``_scan`` from ``q0`` (nq,) with command ``u`` (2,), m, cold, as numpy arrays."""
    q0, u = jnp.asarray(q0, jnp.float64), jnp.asarray(u, jnp.float64)
    out = _ROLLOUT(params, q0, u, jnp.zeros(params.n_rows))
    return jax.tree.map(np.asarray, out)


def t_shape(params, q):
    """The block at q as a shapely polygon (the union of its boxes, turned and placed)."""
    boxes = unary_union([shapely_box(cx - hx, cy - hy, cx + hx, cy + hy) for cx, cy, hx, hy in params.boxes])
    angle = q[4] if params.rotation else params.fixed_angle
    return affinity.translate(affinity.rotate(boxes, angle, origin=(0, 0), use_radians=True), q[2], q[3])


def heading(angle):
    """The unit vector (2,) of ``angle`` (rad)."""
    return np.array([math.cos(angle), math.sin(angle)])


def corner_push(params):
    """A push along (1, 1) / sqrt(2) from the origin into the corner x, y <= 0.2: (q0, u), the
    block turned so that its +y axis points into the corner, the pusher 3 mm behind it."""
    angle = -math.pi / 4 if params.rotation else params.fixed_angle
    axis = np.array([-math.sin(angle), math.cos(angle)]) if params.rotation else heading(math.pi / 4)
    lowest = min(cy - hy for _, cy, _, hy in params.boxes)
    back = (lowest - params.pusher_radius - 0.003) * axis
    if not params.rotation:  # the box's lower left corner, approached along the diagonal
        back = -(0.05 * math.sqrt(2) + params.pusher_radius + 0.003) * axis
    q0 = np.concatenate([back, np.zeros(2)] + ([[angle]] if params.rotation else []))
    return q0, params.u_max * axis


def kkt_gaps(params, data, q, result):
    """Force balance (nq,) N and the linearised gaps phi + J dz (n_rows,) m of one step, from
    problem_data's own matrices (not the solver's reduced form)."""
    Q, b, phi, J = data
    dz = np.array(to_com(JAX_OPS, params, jnp.asarray(q), [result.dq[i] for i in range(params.nq)]))
    return Q @ dz + b - J.T @ result.lam, phi + J @ dz


def wall_forces(params, J, lam):
    """The force of each wall on the block (n_walls, 2), N, for at most two walls: its rows'
    J[:, block] * lambda, summed (the walls' rows follow the pusher's, two pairs per wall, one
    row per pair and cone edge)."""
    assert len(params.walls) <= NEAREST_WALLS
    k = 2 if params.friction else 1
    start, per_wall = params.n_pairs * k, 2 * k
    rows = J[start:start + per_wall * len(params.walls), 2:4] * lam[start:start + per_wall * len(params.walls), None]
    return rows.reshape(len(params.walls), per_wall, 2).sum(axis=1)


# --- walls ---------------------------------------------------------------------------------

@pytest.mark.parametrize("params", [BOX_CORNER, T_CORNER], ids=["box", "pusht"])
def test_a_block_pushed_into_a_corner_stops_without_penetrating(params):
    """Pushed diagonally into two walls the block travels, then stops: over the last 10 steps
    it moves less than 1e-6 m per step while the pusher is still commanded 0.02 m per step;
    no corner of it (shapely's outline) crosses a wall by more than 0.1 mm, at every rho; and
    each wall pushes it back into the free side."""
    q0, u = corner_push(params)
    for rho in RHOS:
        qs, results, (_, _, _, J) = rollout(params.replace(rho=rho), q0, u)
        assert results.converged.all()
        moved = np.linalg.norm(np.diff(qs[:, 2:4], axis=0), axis=1)
        assert moved[:10].min() > 1e-3 and moved[-10:].max() < 1e-6, moved
        for q in qs[1:]:
            corners = np.asarray(t_shape(params, q).exterior.coords)
            for nx, ny, d in params.walls:
                assert (corners @ [nx, ny] - d).min() > -TOLERANCE, (rho, q)
        for (nx, ny, _), force in zip(params.walls, wall_forces(params, J[-1], results.lam[-1])):
            assert force @ [nx, ny] > 0.1, force  # N, of the pusher's 2 N


@pytest.mark.parametrize("mu", [0.25, 0.5])
def test_friction_on_a_wall_holds_inside_the_cone_and_slides_on_its_edge(mu):
    """A square on the floor y >= 0, pressed at its top left corner along (cos a, -sin a):
    the floor's friction cone holds the push when cot(a) < mu (the block stays while the
    pusher's command has 0.02 cos(a) m along the floor; the floor's force is the push's,
    reversed) and gives way when cot(a) > mu (the block slides along +x, held back by a
    friction force of mu times the floor's normal force, Coulomb's law).  The pusher's own
    contact has the same mu, small enough here that the block slides rather than pivots."""
    params = SLIDER.replace(mu=mu, rho=1e-6)
    for angle in np.radians([30.0, 45.0, 60.0, 70.0, 80.0]):
        if abs(1.0 / math.tan(angle) - mu) < 0.1:
            continue  # too near the cone's edge to call
        push = np.array([math.cos(angle), -math.sin(angle)])
        pusher = np.array([-0.05, 0.1]) - (params.pusher_radius + 1e-4) * push
        q0 = np.concatenate([pusher, [0.0, 0.05 + 1e-5, 0.0]])
        qs, results, (_, _, _, J) = rollout(params, q0, params.u_max * push)
        assert results.converged.all()
        if 1.0 / math.tan(angle) < mu:  # held: the block stays all along, the pusher stalls
            floor = wall_forces(params, J[-1], results.lam[-1])[0]  # N, (tangential, normal)
            assert floor[1] > 1.0 and abs(qs[-1, 4]) < 1e-3
            slid = qs[-1, 2] - qs[1, 2]  # m
            assert abs(slid) < 1e-3 * STEPS * params.u_max * math.cos(angle), (mu, angle, slid)
            pusher_force = (J[-1, :2, 2:4] * results.lam[-1, :2, None]).sum(axis=0)
            np.testing.assert_allclose(floor, -pusher_force, atol=1e-3)
        else:  # the third step, while the pusher still presses on the corner
            floor = wall_forces(params, J[2], results.lam[2])[0]
            assert floor[1] > 0.5 and results.dq[2, 2] > 1e-4 and abs(results.dq[2, 4]) < 1e-4, (mu, angle)
            np.testing.assert_allclose(floor[0] / floor[1], -mu, rtol=1e-2)  # rho smooths the edge


def test_walls_complementarity_and_force_balance_on_every_row():
    """On every step of the corner pushes, from problem_data's own matrices: the forces
    balance the cost (Q dz + b = J' lambda), each row's force times its linearised gap is rho
    (s lambda = rho on the walls' rows as on the pusher's), and the walls' rows are active."""
    for params in (BOX_CORNER, T_CORNER):
        q0, u = corner_push(params)
        for rho in RHOS:
            p = params.replace(rho=rho)
            qs, results, data = rollout(p, q0, u)
            for k in range(STEPS):
                r = jax.tree.map(lambda a: a[k], results)
                balance, gaps = kkt_gaps(p, [d[k] for d in data], qs[k], r)
                assert np.abs(balance).max() < 1e-8
                np.testing.assert_allclose(r.lam * gaps, rho, rtol=1e-6)
            assert results.lam[-1, p.n_pairs * (2 if p.friction else 1):].max() > 0.1  # N


# --- obstacles -----------------------------------------------------------------------------

def _obstacle_pushes():
    """(q0, u) of the T_WORLD pushes: the T pushed (+y) into the disk, the T pushed (+x) into
    the triangle, the pusher driven (+y) into the disk and (+x) into the triangle."""
    params = T_WORLD
    up = np.concatenate([[0.0, -0.15 - 0.132 - params.pusher_radius - 0.003], [0.0, -0.15, 0.0]])
    right = np.concatenate([[-0.15 - 0.132 - params.pusher_radius - 0.003, 0.0], [-0.15, 0.0, -math.pi / 2]])
    far = [-0.25, -0.2, 0.0]  # the T out of the way
    return [(up, [0.0, 0.02]), (right, [0.02, 0.0]), (np.array([0.0, 0.0] + far), [0.0, 0.02]),
            (np.array([0.0, -0.02] + far), [0.02, 0.0])]


def test_obstacles_are_not_entered_and_hold_the_pushes():
    """At every rho, no step's block (a shapely polygon shrunk by 0.1 mm) overlaps the disk or
    the triangle, and the pusher's disk, shrunk alike, does not either; every step's
    s * lambda = rho and forces balance on every row (from problem_data); the pusher driven
    head-on into the disk stops on it, the disk holding its spring's force k_a (u - dp)."""
    params = T_WORLD
    disk = Point(DISK[:2]).buffer(DISK[2], quad_segs=256)
    triangle = Polygon(TRIANGLE)
    for rho in RHOS:
        p = params.replace(rho=rho)
        for index, (q0, u) in enumerate(_obstacle_pushes()):
            qs, results, data = rollout(p, q0, u)
            assert results.converged.all()
            nearest = np.inf  # m, the pushed body's least distance to an obstacle
            for k in range(STEPS):
                q = qs[k + 1] if k + 1 < STEPS else results.q_next[-1]
                block = t_shape(p, q).buffer(-TOLERANCE)
                pusher = Point(q[:2]).buffer(p.pusher_radius - TOLERANCE)
                for shape in (disk, triangle):
                    assert not block.intersects(shape) and not pusher.intersects(shape), (rho, index, k, q)
                    nearest = min(nearest, (block if index < 2 else pusher).distance(shape) - TOLERANCE)
                r = jax.tree.map(lambda a: a[k], results)
                balance, gaps = kkt_gaps(p, [d[k] for d in data], qs[k], r)
                assert np.abs(balance).max() < 1e-8
                np.testing.assert_allclose(r.lam * gaps, rho, rtol=1e-6)
            if index == 2:  # head-on into the disk: stopped below it, pressed with the spring's force
                pusher = results.q_next[-1][:2]
                assert abs(pusher[0]) < 1e-4 and abs(np.diff(qs[-5:, 1])).max() < 1e-7  # the triangle: rho / gap
                assert DISK[1] - DISK[2] - p.pusher_radius - 1e-3 < pusher[1] < DISK[1] - DISK[2] - p.pusher_radius
                spring = p.k_a * (u[1] - results.dq[-1][1])
                assert 1.9 < spring and abs(spring - 2.0) < 0.05  # N, the pusher stalls
            assert nearest < 1e-3, (rho, index, nearest)  # the push reached its obstacle


def test_world_gaps_match_shapely():
    """For random separated states the smallest gap of each obstacle's pairs (and of each
    wall's) is shapely's distance from the block (or pusher) to it."""
    params = T_WORLD
    gaps_of = jax.jit(lambda q: problem_data(params, q, jnp.zeros(2))[2])
    rng = np.random.default_rng(3)
    disk, triangle = Point(DISK[:2]).buffer(DISK[2], quad_segs=1024), Polygon(TRIANGLE)
    k = 2  # rows per pair (friction)
    n_wall, n_boxes, n_corners = 2, 2, 8  # pairs: the wall's facing edge, boxes, box corners
    checked = 0
    while checked < 20:
        q = np.concatenate([rng.uniform(-0.25, 0.25, 4), rng.uniform(-math.pi, math.pi, 1)])
        block, pusher = t_shape(params, q), Point(q[:2])
        if block.distance(pusher) < 0.03 or block.intersects(disk) or block.intersects(triangle) \
                or block.bounds[3] > 0.25 or pusher.distance(disk) < 0.03 or pusher.distance(triangle) < 0.03:
            continue
        rows = np.asarray(gaps_of(jnp.asarray(q)))[::k][n_boxes:]  # one row per world pair
        wall, rows = rows[:n_wall], rows[n_wall:]
        assert abs(wall.min() - (0.25 - block.bounds[3])) < 1e-9
        with_disk, rows = rows[:n_boxes + 1], rows[n_boxes + 1:]
        assert abs(with_disk[:n_boxes].min() - block.distance(disk)) < 1e-6
        assert abs(with_disk[n_boxes] - (pusher.distance(disk) - params.pusher_radius)) < 1e-6
        assert abs(rows[:-1].min() - block.distance(triangle)) < 1e-9
        assert len(rows) == n_corners + 3 * n_boxes + 1
        assert abs(rows[-1] - (pusher.distance(triangle) - params.pusher_radius)) < 1e-9
        checked += 1


# --- gradients, the planner's trace, bad input -------------------------------------------

def test_gradients_through_world_contact_match_finite_differences():
    """d q_next / d (q, u, rho) against central differences at states in contact with a wall,
    the disk and the triangle (the T pressed on them, the pusher on the disk): the implicit
    gradients hold on the world's rows, where the solve runs over the configuration."""
    from test_dynamics import check_gradients

    params, rho = T_WORLD, 1e-4
    into_wall = (np.array([-0.2, 0.05 - 0.132 - params.pusher_radius - 0.003, -0.2, 0.05, 0.0]), [0.0, 0.02])
    states = []
    for q0, u in _obstacle_pushes()[:3] + [into_wall]:
        qs, _, _ = rollout(params.replace(rho=rho), q0, u)
        states.append((qs[-1], np.asarray(u)))
    wall = states[-1][0]
    assert abs(t_shape(params, wall).bounds[3] - 0.25) < 1e-3  # the last one presses on the wall
    for q, u in states:
        assert np.abs(check_gradients(params, q, u, rho, reverse=False)).max() > 0.1


def test_the_planners_casadi_trace_of_world_contact_is_the_simulators():
    """kkt_residual traced by CasADi (the planner's constraints) equals the JAX trace on the
    world's rows, at a state touching the disk and triangle and near the wall."""
    import casadi as ca

    params = T_WORLD
    q0, u = _obstacle_pushes()[1]
    qs, results, _ = rollout(params, q0, u)
    q, dq, sigma = qs[-1], results.dq[-1], results.sigma[-1]
    jax_value = np.array([float(v) for v in kkt_residual(JAX_OPS, params, jnp.asarray(q), jnp.asarray(u),
                                                         jnp.asarray(dq), jnp.asarray(sigma))])
    x = ca.SX.sym("x", params.nq)
    expr = ca.vertcat(*kkt_residual(casadi_ops(), params, [x[i] for i in range(params.nq)], list(u), list(dq),
                                    list(sigma)))
    casadi_value = np.asarray(ca.Function("r", [x], [expr])(q)).ravel()
    assert len(casadi_value) == params.nq + params.n_rows
    np.testing.assert_allclose(casadi_value, jax_value, atol=1e-12)
    assert np.abs(jax_value).max() < 1e-8  # and it is the answer's residual


@pytest.mark.parametrize("field, value, named", [
    ("walls", ((0.0, 2.0, 0.1),), "unit vector, got wall (0.0, 2.0, 0.1)"),
    ("walls", ((0.0, 1.0),), "3 finite numbers (normal x, normal y, d), got (0.0, 1.0)"),
    ("walls", ((0.0, 1.0, float("nan")),), "got (0.0, 1.0, nan)"),
    ("walls", 0.3, "walls must be a sequence, got 0.3"),
    ("disks", ((0.0, 0.0, -0.1),), "radius must be > 0 (m), got disk (0.0, 0.0, -0.1)"),
    ("polygons", (((0.0, 0.0), (0.0, 1.0), (1.0, 0.0)),), "counterclockwise, got polygon ((0.0, 0.0), (0.0, 1.0)"),
    ("polygons", (((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.9, 0.2)),), "(vertex 3 does not turn left)"),
    ("polygons", (((0.0, 0.0), (1.0, 0.0)),), "at least 3 vertices, got polygon ((0.0, 0.0), (1.0, 0.0))"),
    ("polygons", (((0.0, 0.0), (1.0, 0.0), (1.0,)),), "2 finite numbers (x, y), got (1.0,)"),
])
def test_bad_world_geometry_is_refused_by_name(field, value, named):
    with pytest.raises(ValueError, match=re.escape(named)):
        preset("pusht", **{field: value})


def test_gym_arena_walls_are_gym_pushts_inner_faces():
    """Each wall of gym_arena_walls, mapped to gym-pusht's frame, is one of its walls' inner
    faces (7 and 504 px on both axes), with the arena (gym-pusht's centre, 256 px) on its
    free side; every preset takes them."""
    walls = gym_arena_walls()
    faces = set()
    for nx, ny, d in walls:
        on_wall = d * np.array([nx, ny])  # the wall's point nearest the origin, m
        along = np.array([-ny, nx])
        ends = points_to_gym(np.stack([on_wall - 0.3 * along, on_wall + 0.3 * along]))
        axis = int(np.argmax(np.abs(ends[0] - ends[1]) < 1e-9))  # the gym axis the face holds fixed
        np.testing.assert_allclose(ends[:, axis], ends[0, axis], atol=1e-9)
        faces.add((axis, round(float(ends[0, axis]), 9)))
        inside = points_to_gym(on_wall + 0.01 * np.array([nx, ny]))
        assert abs(inside[axis] - 256.0) < abs(ends[0, axis] - 256.0)
    assert faces == {(a, f) for a in (0, 1) for f in WALLS_PX}
    for name in ("box", "pusht_norot", "pusht", "pusht_gym"):
        assert preset(name, walls=walls).walls == walls
