"""The gym-pusht bridge: the frame map against gym-pusht's own geometry, the action adapter
against its PD agent, and success taken from its own info."""
import math

import gymnasium as gym
import jax
import numpy as np
import pytest

import logpush_env  # noqa: F401
from logpush_env import gym_frame as frame
from logpush_env import gym_pusht as bridge
from logpush_env.coverage import coverage, outline
from logpush_env.params import GOAL_ANGLE, preset

pytest.importorskip("gym_pusht")
PARAMS = preset("pusht")
GOAL = np.array([0.0, 0.0, GOAL_ANGLE])


@pytest.fixture(scope="module")
def env():
    made = bridge.GymPushTEnv()
    yield made
    made.close()


def random_states(n, seed=0):
    """gym-pusht states (agent x, y, block X, Y, theta) like its reset's, px and rad."""
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(50, 450, (n, 2)), rng.uniform(100, 400, (n, 2)), rng.uniform(-np.pi, np.pi, n)])


def test_maps_round_trip():
    for s in random_states(50):
        np.testing.assert_allclose(frame.state_to_gym(frame.state_to_logpush(s)), s, atol=1e-9)
        q = frame.state_to_logpush(s)
        np.testing.assert_allclose(frame.state_to_logpush(frame.state_to_gym(q)), q, atol=1e-12)
    points = np.random.default_rng(1).uniform(-0.4, 0.4, (20, 2))
    np.testing.assert_allclose(frame.points_to_logpush(frame.points_to_gym(points)), points, atol=1e-12)


def test_map_keeps_distances_and_angles():
    a, b = np.array([100.0, 200.0]), np.array([400.0, 50.0])
    la, lb = frame.points_to_logpush(a), frame.points_to_logpush(b)
    assert np.linalg.norm(la - lb) == pytest.approx(np.linalg.norm(a - b) / frame.SCALE)
    # a rotation by pi, not a mirror: the orientation of a triangle is kept
    c = np.array([300.0, 400.0])
    cross = lambda p, q, r: (q - p)[0] * (r - p)[1] - (q - p)[1] * (r - p)[0]  # noqa: E731
    assert np.sign(cross(a, b, c)) == np.sign(cross(la, lb, frame.points_to_logpush(c)))


def test_goal_maps_to_the_logpush_goal_with_full_coverage():
    goal = frame.pose_to_logpush(frame.GOAL_PX)
    np.testing.assert_allclose(goal, GOAL, atol=1e-12)
    assert float(coverage(PARAMS.boxes, goal, GOAL)) == pytest.approx(1.0, abs=1e-9)


def test_logpush_coverage_equals_gym_pusht_coverage(env):
    env.reset(seed=0)
    world = env.world
    theirs, poses = [], []
    for s in random_states(60, seed=2):
        world.block.angle = s[4]
        world.block.position = tuple(s[2:4])
        theirs.append(world._get_coverage())
        poses.append(frame.pose_to_logpush(np.array([*world.block.position, world.block.angle])))
    ours = jax.jit(jax.vmap(lambda pose: coverage(PARAMS.boxes, pose, GOAL)))(np.array(poses))  # one compile
    assert np.max(np.abs(np.array(theirs) - np.asarray(ours))) < 1e-3


def test_keypoints_map_to_the_logpush_outline(env):
    """gym-pusht's eight keypoints, mapped, are the corners of LogPush's outline of the mapped pose."""
    env.reset(seed=3)
    world = env.world
    keypoints = frame.points_to_logpush(world.get_keypoints(world._block_shapes))
    pose = frame.pose_to_logpush([*world.block.position, world.block.angle])
    c, s = math.cos(pose[2]), math.sin(pose[2])
    corners = outline(PARAMS.boxes) @ np.array([[c, -s], [s, c]]).T + pose[:2]
    # every outline corner is one of the keypoints (the keypoints also hold the bar's two inner corners)
    distance = np.linalg.norm(corners[:, None] - keypoints[None], axis=-1).min(axis=1)
    assert distance.max() < 1e-9


def test_pd_coefficients_reproduce_gym_pusht_agent(env):
    """Against pymunk: the agent's position after one step from a moving start."""
    env.reset(seed=4)
    world = env.world
    world.agent.velocity = (120.0, -80.0)
    x0, v0 = np.array(world.agent.position), np.array(world.agent.velocity)
    target = np.array([300.0, 120.0])
    world.step(target)
    a, b, c = env.coefficients
    np.testing.assert_allclose(np.array(world.agent.position), a * x0 + b * v0 + c * target, atol=1e-9)


def test_agent_lands_on_the_commanded_position(env):
    """In free space (the pusher far from the block) the adapter lands the agent within 0.5 mm."""
    rng = np.random.default_rng(5)
    env.reset(options={"reset_to_state": np.array([-0.3, -0.3, 0.25, 0.25, 0.3])})
    errors = []
    for _ in range(25):
        action = rng.uniform(-1, 1, 2)
        desired = np.clip(env.q[:2] + action * PARAMS.u_max, -PARAMS.pusher_bound, PARAMS.pusher_bound)
        env.step(action)
        errors.append(np.abs(env.q[:2] - desired).max())
    assert max(errors) < 5e-4


def test_plain_target_lags_behind():
    env = bridge.GymPushTEnv(adapter="target")
    env.reset(options={"reset_to_state": np.array([-0.3, -0.3, 0.25, 0.25, 0.3])})
    start = env.q[:2].copy()
    env.step(np.array([1.0, 0.0]))
    moved = env.q[0] - start[0]
    assert 0 < moved < 0.5 * PARAMS.u_max  # a quarter of the way, about


def test_reset_to_state_places_the_block_exactly(env):
    q = np.array([0.3, -0.3, 0.05, -0.02, 1.2])
    obs, info = env.reset(options={"reset_to_state": q})
    np.testing.assert_allclose(env.q, q, atol=1e-9)
    np.testing.assert_allclose(obs, [q[0], q[1], q[2], q[3], math.cos(q[4]), math.sin(q[4])], atol=1e-6)
    assert env.observation_space.contains(obs)


def test_success_comes_from_gym_pusht_info(env, monkeypatch):
    obs, info = env.reset(options={"reset_to_state": np.array([0.3, 0.3, 0.0, 0.0, GOAL_ANGLE])})
    assert info["coverage"] > 0.99
    _, reward, terminated, _, info = env.step(np.zeros(2))
    assert info["is_success"] and terminated and reward == pytest.approx(1.0)
    world_step = env.world.step

    def contradicting(action):  # gym-pusht says no, whatever the coverage
        out = world_step(action)
        out[4]["is_success"] = False
        return out[0], out[1], False, out[3], out[4]

    monkeypatch.setattr(env.world, "step", contradicting)
    _, _, terminated, _, info = env.step(np.zeros(2))
    assert not info["is_success"] and not terminated and info["coverage"] > 0.95


def test_bad_input_is_refused(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="obs_type"):
        bridge.GymPushTEnv(obs_type="rgb")
    with pytest.raises(ValueError, match="adapter"):
        bridge.GymPushTEnv(adapter="magic")
    with pytest.raises(ValueError, match="rho"):
        bridge.GymPushTEnv(rho=-1.0)


def test_registered_env_runs_a_stored_agent():
    """A LogPush learner runs unchanged in gym-pusht (the registered id, its time limit)."""
    from agents.evaluation.episodes import run_episode
    from agents.models import load_agent

    env = gym.make("logpush_env/GymPushT-v0")
    agent = load_agent("models/pusht_shac/seed_0")
    row, states = run_episode(env, agent, seed=0, max_steps=40)
    assert row["steps"] == len(states) - 1 <= 40
    assert 0.0 <= row["max_coverage"] <= 1.0 and np.all(np.isfinite(states))
    assert env.unwrapped.params.name == "pusht" and env.spec.max_episode_steps == 300


def test_evaluate_and_compare_in_gym_pusht(tmp_path, capsys, cli_error):
    """``logpush evaluate --world gym-pusht`` and ``logpush compare --world gym-pusht`` on a stored
    agent: LeRobot's metrics, the LogPush success beside each row, gym-pusht's seeds."""
    import csv
    import json

    from logpush_env.cli import main

    main(["evaluate", "--model", "models/pusht_shac/seed_0", "--world", "gym-pusht", "--episodes", "2",
          "--first-seed", "5", "--out", str(tmp_path / "eval"), "--no-progress"])
    result = json.loads(capsys.readouterr().out)
    assert result["world"] == "gym-pusht" and result["episodes"] == 2 and result["first_seed"] == 5
    assert 0 <= result["success_rate"] <= 1 and 0 <= result["max_reward_mean"] <= 1
    assert result["max_reward_ci"][0] <= result["max_reward_mean"] <= result["max_reward_ci"][1]
    with open(tmp_path / "eval" / "episodes.csv", newline="") as f:
        assert [int(r["seed"]) for r in csv.DictReader(f)] == [5, 6]
    beside = tmp_path / "beside.csv"
    beside.write_text("method,success_rate\nshac,0.75\n")
    main(["compare", "--world", "gym-pusht", "--methods", "shac", "--tasks", "2", "--sweep", "1e-3",
          "--max-steps", "20", "--out", str(tmp_path / "cmp"), "--beside", str(beside), "--no-progress"])
    summary = json.loads(capsys.readouterr().out)["summary"]
    assert [row["method"] for row in summary] == ["shac"] and summary[0]["logpush_success"] == 0.75
    assert 0 <= summary[0]["max_reward_mean"] <= 1 and summary[0]["runs"] == 5
    with open(tmp_path / "cmp" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5 * 2 and {float(r["exec_rho"]) for r in rows} == {1e-4}  # learners run once, not per rho
    assert "gym-pusht episodes" in (tmp_path / "cmp" / "summary.md").read_text()
    assert "box" in cli_error(["compare", "--world", "gym-pusht", "--preset", "box", "--out", str(tmp_path / "x")])


def test_adapter_tracks_the_agent_velocity_without_info():
    """The velocity the adapter carries forward through the PD law equals pymunk's over whole
    episodes in which the pusher pushes the block (to 1e-9 px/s), and the adapter is built
    from gym-pusht's observation alone."""
    env = bridge.GymPushTEnv(model="pusht_gym")
    rng = np.random.default_rng(6)
    worst, contact_steps = 0.0, 0
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        for _ in range(200):
            towards = env.q[2:4] - env.q[:2]
            action = np.clip(towards / np.linalg.norm(towards) + 0.5 * rng.normal(size=2), -1, 1)
            obs, _, terminated, _, _ = env.step(action)
            contact_steps += env.world.n_contact_points > 0
            worst = max(worst, float(np.abs(env.velocity_px - np.array(env.world.agent.velocity)).max()))
            np.testing.assert_array_equal(env.agent_px, np.array(env.world.agent.position))
            if terminated:
                break
    env.close()
    assert contact_steps > 100 and worst < 1e-9


def test_gym_pixels_come_from_gym_pushts_pixels_agent_pos():
    env = bridge.GymPushTEnv(obs_type="gym_pixels", model="pusht_gym")
    obs, _ = env.reset(seed=7)
    assert env.world.obs_type == "pixels_agent_pos" and obs.shape == (96, 96, 3) and obs.dtype == np.uint8
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(np.array([0.5, -0.5]))
    np.testing.assert_array_equal(obs, env.world.get_obs()["pixels"])
    env.close()


def test_bad_world_input_is_one_line(cli_error, tmp_path):
    assert "'box' preset" in cli_error(["evaluate", "--model", "models/box_shac", "--world", "gym-pusht"])
    assert "first_seed must be >= 0" in cli_error(["evaluate", "--model", "models/pusht_gym_shac/seed_0", "--world",
                                                   "gym-pusht", "--first-seed", "-5"])
    blocked = tmp_path / "file"
    blocked.write_text("")
    assert "cannot use" in cli_error(["calibrate", "--out", str(blocked / "sub"), "--random-episodes", "1"])
