"""The hard suite (``logpush_env.hard_tasks``, ``hard/<split>``): every task valid (no overlap
of block, pusher and world at the start, a goal free of the world, checked here with shapely
on its own), hard in its kind's way, deterministic per seed, splits disjoint; the env resets
to a seed's task and checks given states against the world; both rasterizers draw the world."""
import math

import gymnasium as gym
import numpy as np
import pytest
from shapely.geometry import LineString, Point
from shapely.geometry import Polygon as ShapelyPolygon

import logpush_env  # noqa: F401  (registers the ids)
from agents.evaluation.suites import SPLIT_SEEDS, get_suite
from logpush_env import hard_tasks as H
from logpush_env.gym_raster import COLORS, render_gym_frames
from logpush_env.params import preset
from logpush_env.raster import render_frames
from logpush_env.registration import HARD_ID
from logpush_env.rendering import Renderer, block_polygon
from logpush_env.style import WORLD_COLOR, rgb

SEEDS = [*range(6), *get_suite("hard/test", 12).seeds, *get_suite("hard/validation", 12).seeds]


def blocked_sides(params):
    """Each wall's blocked side as a large shapely polygon, and each obstacle's shape."""
    walls = []
    for nx, ny, d in params.walls:
        n, t = np.array([nx, ny]), np.array([-ny, nx])
        walls.append(ShapelyPolygon([d * n + 9 * t, d * n - 9 * t, d * n - 9 * t - 9 * n, d * n + 9 * t - 9 * n]))
    obstacles = [Point(x, y).buffer(a, 256) for x, y, a in params.disks] + [ShapelyPolygon(p) for p in params.polygons]
    return walls, obstacles


def shape(params, pose):
    return ShapelyPolygon(block_polygon(params.boxes, pose))


@pytest.mark.parametrize("seed", SEEDS)
def test_every_task_is_valid_and_hard_in_its_kind(seed):
    task = H.make_task(seed)
    params, q, goal = task.params, task.q0, task.goal
    assert task.kind == H.KINDS[seed % 3] and params.rotation and params.friction
    block, goal_block = shape(params, q[2:]), shape(params, goal)
    pusher = Point(q[:2]).buffer(params.pusher_radius, 256)
    walls, obstacles = blocked_sides(params)
    assert block.distance(pusher) >= H.START_CLEARANCE - 1e-9
    assert np.all(np.abs(q[:2]) <= params.pusher_bound)
    for other in walls + obstacles:
        assert block.distance(other) >= H.START_CLEARANCE - 1e-9
        assert goal_block.distance(other) >= H.TOUCH - 1e-9
    for other in obstacles:
        assert pusher.distance(other) >= H.TOUCH - 1e-9
    if task.kind == "obstacle":  # the straight push collides: the block's swept path meets an obstacle
        turn = (goal[2] - q[4] + math.pi) % (2 * math.pi) - math.pi
        poses = [q[2:] + s * np.array([*(goal[:2] - q[2:4]), turn]) for s in np.linspace(0, 1, 101)]
        assert any(shape(params, p).intersects(o) for p in poses for o in obstacles)
        assert LineString([q[2:4], goal[:2]]).length > 0.4
    elif task.kind == "wall":  # the goal within 1 mm of a wall (or two: a corner)
        gaps = sorted(goal_block.distance(w) for w in walls)
        assert gaps[0] == pytest.approx(H.WALL_GAP, abs=1e-9) and not obstacles
    else:  # the goal T's stem in the pocket, SLOT_CLEARANCE from each post and the floor
        assert [goal_block.distance(o) for o in obstacles] == pytest.approx([H.SLOT_CLEARANCE] * 2, abs=1e-9)
        assert goal_block.distance(walls[0]) == pytest.approx(H.SLOT_CLEARANCE, abs=1e-9)
        assert np.allclose(goal, H.slot_geometry(params)[0]) and goal_block.buffer(H.SLOT_CLEARANCE * 1.5).intersects(
            obstacles[0]) and goal_block.buffer(H.SLOT_CLEARANCE * 1.5).intersects(obstacles[1])


def test_tasks_are_deterministic_per_seed_and_differ_between_seeds():
    for seed in (0, 1, 2, 1_000_004):
        a, b = H.make_task(seed), H.make_task(seed)
        assert a.kind == b.kind and a.params == b.params
        np.testing.assert_array_equal(a.q0, b.q0)
        np.testing.assert_array_equal(a.goal, b.goal)
    starts = {tuple(H.make_task(s).q0) for s in range(0, 30, 3)}
    assert len(starts) == 10
    wall_goals = {tuple(H.make_task(s).goal) for s in range(1, 31, 3)}
    assert len(wall_goals) == 10


def test_hard_suites_have_disjoint_splits_of_every_kind_and_leave_the_others_unchanged():
    suites = {split: get_suite(f"hard/{split}") for split in SPLIT_SEEDS}
    seen = set()
    for split, suite in suites.items():
        assert suite.name == f"hard/{split}" and suite.env_id == HARD_ID
        assert suite.seeds[0] == SPLIT_SEEDS[split] and not seen & set(suite.seeds)
        seen |= set(suite.seeds)
        assert {H.kind_of(s) for s in suite.seeds} == set(H.KINDS)
    assert get_suite("pusht/test") == ("pusht/test", "logpush_env/PushT-v0", tuple(range(1_000_000, 1_000_100)), None)
    with pytest.raises(ValueError, match="'harder/test'"):
        get_suite("harder/test")


def test_bad_input_is_refused_with_the_value_named():
    task = H.make_task(0)  # obstacle: a disk at (0, -0.04)
    inside = task.q0.copy()
    inside[2:4] = H.OBSTACLE_DISKS[0][:2]
    with pytest.raises(ValueError, match="disk 0"):
        H.check_configuration(task.params, inside, task.goal)
    pusher_in = task.q0.copy()
    pusher_in[:2] = np.mean(H.OBSTACLE_POLYGONS[0], axis=0)
    with pytest.raises(ValueError, match="pusher .* overlaps polygon 0"):
        H.check_configuration(task.params, pusher_in, task.goal)
    with pytest.raises(ValueError, match="goal .* overlaps disk 0"):
        H.check_configuration(task.params, task.q0, np.array([0.0, -0.04, 0.0]))
    with pytest.raises(ValueError, match="'spiral'"):
        H.kind_params("spiral")
    with pytest.raises(ValueError, match="-1"):
        H.make_task(-1)
    with pytest.raises(ValueError, match="'box'"):
        gym.make(HARD_ID, preset="box")


def test_env_resets_to_the_task_of_its_seed_and_checks_given_states():
    env = gym.make(HARD_ID)
    obs, info = env.reset(seed=3)
    task = env.unwrapped.task
    assert task.kind == "obstacle" and env.unwrapped.params == task.params
    np.testing.assert_allclose(env.unwrapped.q, task.q0)
    np.testing.assert_allclose(env.unwrapped.goal, task.goal)
    np.testing.assert_allclose(obs[-4:], [*task.goal[:2], math.cos(task.goal[2]), math.sin(task.goal[2])], atol=1e-6)
    assert env.observation_space.contains(obs) and not info["is_success"]
    moved = task.q0 + np.array([0.0, 0.0, 0.0, 0.0, 0.1])
    env.reset(options={"reset_to_state": moved})  # no seed, a given state: the same task and world
    assert env.unwrapped.task is task and env.unwrapped.params == task.params
    np.testing.assert_allclose(env.unwrapped.q, moved)
    env.reset()
    assert env.unwrapped.task is not task  # no seed, nothing given: a new task
    inside = task.q0.copy()
    inside[2:4] = H.OBSTACLE_DISKS[0][:2]
    with pytest.raises(ValueError, match="disk 0"):
        env.reset(seed=3, options={"reset_to_state": inside})
    crossing = np.array([0.0, 0.0, 0.0, 0.44, 0.0])  # the bar across gym-pusht's upper wall
    with pytest.raises(ValueError, match="wall 3"):
        gym.make("logpush_env/PushT-v0", walls=True).reset(seed=0, options={"reset_to_state": crossing})


def world_pixels(params, size):
    """Pixel (row, col) of each disk's and polygon's centre at ``size`` (LogPush's framing)."""
    centres = [(x, y) for x, y, _ in params.disks] + [tuple(np.mean(p, axis=0)) for p in params.polygons]
    w = params.workspace
    return [(int((w - y) / (2 * w) * size), int((x + w) / (2 * w) * size)) for x, y in centres]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_both_rasterizers_draw_the_world(seed):
    task = H.make_task(seed)
    params, q, goal = task.params, task.q0, task.goal
    frame = render_frames(params, q[None], goal, size=96)[0]
    reference = Renderer(96).render(params, q[2:], q[:2], goal)
    assert np.abs(frame.astype(float) - reference).mean() < 1.0  # as matplotlib draws it, to 1/255 on average
    world = np.round(255 * np.array(rgb(WORLD_COLOR)))
    for row, col in world_pixels(params, 96):
        np.testing.assert_array_equal(frame[row, col], world)
    if params.walls:  # the blocked side of a wall in the frame, 0.01 m beyond it
        nx, ny, d = next(wall for wall in params.walls if abs(wall[2]) < params.workspace - 0.02)
        x, y = (d - 0.01) * np.array([nx, ny]) + np.array([-ny, nx]) * 0.2
        row, col = world_pixels(params.replace(walls=(), disks=((x, y, 0.01),), polygons=()), 96)[0]
        np.testing.assert_array_equal(frame[row, col], world)
    gym_frame = render_gym_frames(params, q[None], goal)[0]
    plain = render_gym_frames(preset("pusht"), q[None], goal)[0]
    grey = np.all(gym_frame == COLORS["wall"], axis=-1) & ~np.all(plain == COLORS["wall"], axis=-1)
    expected = {"obstacle": 150, "wall": 200, "slot": 600}[task.kind]  # pixels of the world beyond gym-pusht's walls
    assert grey.sum() > expected
