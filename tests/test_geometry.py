"""Geometry against an independent geometry library (shapely) and against calculus."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import Point, Polygon
from shapely.geometry import box as shapely_box

from logpush_env.coverage import coverage, outline
from logpush_env.geometry import block_contacts, inner_faces
from logpush_env.ops import JAX_OPS
from logpush_env.params import preset

contacts = jax.jit(lambda params, q: block_contacts(JAX_OPS, params, [q[i] for i in range(params.nq)]))


def world_box(box, pose):
    cx, cy, hx, hy = box
    poly = shapely_box(cx - hx, cy - hy, cx + hx, cy + hy)
    return affinity.translate(affinity.rotate(poly, pose[2], origin=(0, 0), use_radians=True), pose[0], pose[1])


def random_configs(rng, n, rotation=True):
    block = rng.uniform(-0.2, 0.2, (n, 2))
    theta = rng.uniform(-math.pi, math.pi, (n, 1))
    pusher = block + rng.uniform(-0.2, 0.2, (n, 2))
    return np.concatenate([pusher, block] + ([theta] if rotation else []), axis=1)


def test_signed_distance_matches_shapely_outside_and_depth_inside():
    params = preset("pusht")
    rng = np.random.default_rng(0)
    for q in random_configs(rng, 300):
        result = contacts(params, q)
        for c, box in zip(result, params.boxes):
            poly = world_box(box, (q[2], q[3], q[4]))
            p = Point(q[0], q[1])
            d = poly.exterior.distance(p)
            if poly.contains(p):
                # inside: at least the distance to the nearest face (inner faces may be skipped)
                assert float(c.phi) + params.pusher_radius <= -d + 1e-12
            else:
                assert float(c.phi) + params.pusher_radius == pytest.approx(d, abs=1e-12)


def test_normal_is_the_gradient_of_the_distance_and_witness_lies_on_the_box():
    params = preset("pusht")
    rng = np.random.default_rng(1)
    phi_of = jax.jit(lambda q: jnp.stack([c.phi for c in block_contacts(JAX_OPS, params, [q[i] for i in range(5)])]))
    jacobian = jax.jit(jax.jacfwd(phi_of))
    for q in random_configs(rng, 100):
        q = jnp.asarray(q)
        grad = jacobian(q)
        for c, g, box in zip(contacts(params, q), grad, params.boxes):
            assert math.hypot(float(c.nx), float(c.ny)) == pytest.approx(1.0, abs=1e-12)
            eps = 1e-7
            fd = [(phi_of(q.at[i].add(eps)) - phi_of(q.at[i].add(-eps))) / (2 * eps) for i in range(2)]
            i = params.boxes.index(box)
            if float(c.phi) > -params.pusher_radius:  # outside: gradient exists, equals the normal
                assert [float(fd[0][i]), float(fd[1][i])] == pytest.approx([float(c.nx), float(c.ny)], abs=1e-5)
                assert [float(g[0]), float(g[1])] == pytest.approx([float(c.nx), float(c.ny)], abs=1e-9)
            witness = Point(q[2] + c.rx, q[3] + c.ry)
            assert world_box(box, (q[2], q[3], q[4])).exterior.distance(witness) < 1e-9


def test_t_inner_faces_are_found():
    params = preset("pusht")
    bar, stem = inner_faces(params.boxes)
    stem_width = params.boxes[1][2] * 2
    assert bar[3] == pytest.approx((-stem_width / 2, stem_width / 2))  # bar bottom above the stem
    assert stem[2] == pytest.approx((-stem_width / 2, stem_width / 2))  # stem top
    assert all(f is None for f in bar[:3]) and all(f is None for f in (stem[0], stem[1], stem[3]))
    assert inner_faces(preset("box").boxes) == ((None,) * 4,)


def test_inside_the_t_the_exit_never_points_into_the_other_box():
    """With the pusher centre inside the stem near the junction, the stem's row must not
    point up into the bar; inside the bar above the stem, the bar's row must not point down."""
    params = preset("pusht")
    (_, bar_y, _, bar_h), (_, stem_y, _, stem_h) = params.boxes
    for y in np.linspace(stem_y + stem_h - 0.02, stem_y + stem_h - 1e-4, 5):
        stem = contacts(params, jnp.array([0.003, y, 0.0, 0.0, 0.0]))[1]
        assert float(stem.ny) < 0.5
    for y in np.linspace(bar_y - bar_h + 1e-4, bar_y - bar_h + 0.01, 5):
        bar = contacts(params, jnp.array([0.003, y, 0.0, 0.0, 0.0]))[0]
        assert float(bar.ny) > -0.5


def test_outline_is_the_union_of_the_boxes():
    for name in ("box", "pusht"):
        params = preset(name)
        union = Polygon(outline(params.boxes))
        assert union.is_valid and union.exterior.is_ccw
        expected = sum(4 * hx * hy for _, _, hx, hy in params.boxes)
        assert union.area == pytest.approx(expected, rel=1e-12)
    assert len(outline(preset("pusht").boxes)) == 8


def test_t_origin_is_the_area_centroid():
    centroid = Polygon(outline(preset("pusht").boxes)).centroid
    assert (centroid.x, centroid.y) == pytest.approx((0.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("name", ["box", "pusht"])
def test_coverage_matches_shapely(name):
    params = preset(name)
    shape = Polygon(outline(params.boxes))
    cover = jax.jit(lambda a, b: coverage(params.boxes, a, b))
    rng = np.random.default_rng(2)

    def placed(pose):
        return affinity.translate(affinity.rotate(shape, pose[2], origin=(0, 0), use_radians=True), pose[0], pose[1])

    for k in range(400):
        goal = rng.uniform([-0.1, -0.1, -math.pi], [0.1, 0.1, math.pi])
        block = rng.uniform([-0.1, -0.1, -math.pi], [0.1, 0.1, math.pi])
        if k % 4 == 0:  # identical poses: edges lie on edges
            block = goal.copy()
        elif k % 4 == 1:  # quarter turns: edges parallel
            block = goal + np.array([0.0, 0.0, math.pi / 2 * rng.integers(1, 4)])
        expected = placed(goal).intersection(placed(block)).area / shape.area
        assert float(cover(block, goal)) == pytest.approx(expected, abs=1e-9)


def test_smoothed_distance_is_close_at_contact_and_its_gradient_is_the_normal():
    exact, smooth = preset("pusht"), preset("pusht", smoothing=0.002)
    phi_of = jax.jit(lambda q: jnp.stack([c.phi for c in block_contacts(JAX_OPS, smooth, [q[i] for i in range(5)])]))
    rng = np.random.default_rng(8)
    worst, jacobian = 0.0, jax.jit(jax.jacfwd(phi_of))
    for q in random_configs(rng, 400):
        a, b = contacts(exact, q), contacts(smooth, q)
        grad = jacobian(jnp.asarray(q))
        for ce, cs, g in zip(a, b, grad):
            if -0.001 < float(ce.phi) < 0.005:  # in or near contact
                worst = max(worst, abs(float(ce.phi) - float(cs.phi)))
            if float(ce.phi) > -smooth.pusher_radius / 2:
                np.testing.assert_allclose([float(g[0]), float(g[1])], [float(cs.nx), float(cs.ny)], atol=1e-9)
    assert worst < 2 * smooth.smoothing**2 / smooth.pusher_radius  # 0.32 mm for 2 mm smoothing


def test_smoothing_makes_the_curvature_continuous_around_a_corner():
    """Along a circle of radius r around the box's corner, the exact distance's second
    derivative jumps where the nearest feature changes from face to corner; the smoothed one's does not."""
    box_corner = (0.05, 0.05)

    def second_derivative_jump(params, dx):
        phi = jax.jit(lambda x: block_contacts(JAX_OPS, params, [x, 0.05 + 0.03, 0.0, 0.0])[0].phi)
        d2 = jax.jit(jax.grad(jax.grad(phi)))
        return abs(float(d2(box_corner[0] + dx)) - float(d2(box_corner[0] - dx)))  # across the boundary

    exact, smooth = preset("box"), preset("box", smoothing=0.002)
    for dx in (1e-6, 1e-8):
        assert second_derivative_jump(exact, dx) > 30.0  # 1/0.03 m: the corner's curvature appears at once
    assert second_derivative_jump(smooth, 1e-6) < 0.1
    assert second_derivative_jump(smooth, 1e-8) < 0.05 * second_derivative_jump(smooth, 1e-6) + 1e-9


def test_bad_smoothing_is_refused():
    with pytest.raises(ValueError, match="smoothing"):
        preset("pusht", smoothing=-0.001)


@pytest.mark.parametrize("smoothing", [0.0, 1e-5])  # e / smoothing reaches -1e4 inside the bar
def test_distance_and_its_derivatives_stay_finite_deep_inside(smoothing):
    params = preset("pusht", smoothing=smoothing)
    def phi(q):
        return jnp.stack([c.phi for c in block_contacts(JAX_OPS, params, [q[i] for i in range(5)])])

    # each jitted whole: one compile apiece, not one per operation of the derivatives
    value, jacobian, hessian = jax.jit(phi), jax.jit(jax.jacfwd(phi)), jax.jit(jax.hessian(lambda x: phi(x).sum()))
    for q in ([0.09, 0.04, 0.0, 0.0, 0.0], [0.0, -0.1, 0.0, 0.0, 0.2], [0.3, 0.3, 0.0, 0.0, 1.0]):
        q = jnp.asarray(q)
        assert np.all(np.isfinite(np.asarray(value(q))))
        assert np.all(np.isfinite(np.asarray(jacobian(q))))
        assert np.all(np.isfinite(np.asarray(hessian(q))))
