"""The Gymnasium API: checkers, registration, options, determinism, bad input."""
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import logpush_env
from logpush_env.coverage import outline

IDS = list(logpush_env.ENV_IDS)


@pytest.mark.parametrize("env_id", IDS)
def test_checkers_pass(env_id):
    check_env(gym.make(env_id).unwrapped)
    sb3_check_env(gym.make(env_id))


@pytest.mark.parametrize("obs_type", ["environment_state_agent_pos", "pixels", "gym_pixels"])
def test_other_observation_types_pass_the_checker(obs_type):
    env = gym.make("logpush_env/PushT-v0", obs_type=obs_type)
    check_env(env.unwrapped, skip_render_check=True)


def test_registration_forms():
    env = gym.make("logpush_env/PushT-v0", rho=1e-3)
    assert env.unwrapped.params.rho == 1e-3 and env.spec.max_episode_steps == 300
    env = gym.make("logpush_env:logpush_env/PushTNoRot-v0")
    assert env.unwrapped.params.name == "pusht_norot"


def test_rho_can_be_set_three_ways():
    env = gym.make("logpush_env/PushT-v0", rho=1e-2)
    env.unwrapped.set_rho(1e-3)
    assert env.unwrapped.params.rho == 1e-3
    _, info = env.reset(seed=0, options={"rho": 1e-5})
    assert env.unwrapped.params.rho == 1e-5 and info["rho"] == 1e-5


def test_geometry_is_exposed():
    params = gym.make("logpush_env/PushT-v0").unwrapped.params
    assert params.pusher_radius > 0 and len(params.boxes) == 2
    assert all(len(b) == 4 for b in params.boxes)


def test_seeded_episodes_are_deterministic():
    def run(seed):
        env = gym.make("logpush_env/PushT-v0")
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(20):
            out.append(env.step(env.action_space.sample())[0])
        return np.array(out)

    np.testing.assert_array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_reset_to_state_and_goal():
    env = gym.make("logpush_env/PushT-v0")
    q = np.array([0.2, -0.2, 0.05, 0.0, 0.3])
    obs, info = env.reset(seed=0, options={"reset_to_state": q, "goal": [0.05, 0.0, 0.3]})
    np.testing.assert_allclose(env.unwrapped.q, q)
    np.testing.assert_allclose(obs, [0.2, -0.2, 0.05, 0.0, math.cos(0.3), math.sin(0.3)], rtol=1e-6)
    assert info["coverage"] == pytest.approx(1.0) and info["is_success"]
    assert info["pos_error"] == pytest.approx(0.0) and info["angle_error"] == pytest.approx(0.0)


def test_success_terminates_and_coverage_reward_is_gym_pushts():
    env = gym.make("logpush_env/PushTNoRot-v0", reward_type="coverage")
    angle = env.unwrapped.params.fixed_angle
    env.reset(seed=0, options={"reset_to_state": [0.3, 0.3, 0.0, 0.0], "goal": [0.0, 0.0, angle]})
    _, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert terminated and not truncated and info["is_success"] and reward == pytest.approx(1.0)


def test_default_reset_distribution():
    env = gym.make("logpush_env/PushT-v0")
    starts = []
    for seed in range(40):
        env.reset(seed=seed)
        starts.append(env.unwrapped.q)
        np.testing.assert_allclose(env.unwrapped.goal, [0.0, 0.0, math.pi / 4])
    starts = np.array(starts)
    w = env.unwrapped.params.workspace
    assert np.all(np.abs(starts[:, :4]) <= w)
    assert starts[:, 4].std() > 1.0  # any angle
    assert np.ptp(starts[:, 2]) > 0.2 and np.ptp(starts[:, 0]) > 0.3


def test_random_goal_is_in_the_observation():
    env = gym.make("logpush_env/PushT-v0", random_goal=True)
    obs, _ = env.reset(seed=1)
    goal = env.unwrapped.goal
    assert obs.shape == (10,)
    np.testing.assert_allclose(obs[6:], [goal[0], goal[1], math.cos(goal[2]), math.sin(goal[2])], rtol=1e-5)


def test_environment_state_is_the_outline_in_order():
    env = gym.make("logpush_env/PushT-v0", obs_type="environment_state_agent_pos")
    obs, _ = env.reset(seed=0, options={"reset_to_state": [0.2, 0.2, 0.0, 0.0, 0.0]})
    vertices = obs["environment_state"].reshape(-1, 2)
    np.testing.assert_allclose(vertices, outline(env.unwrapped.params.boxes))
    assert obs["environment_state"].shape == (16,)
    np.testing.assert_allclose(obs["agent_pos"], [0.2, 0.2])


def test_info_reports_forces_and_the_solver():
    env = gym.make("logpush_env/PushBox-v0")
    env.reset(seed=0, options={"reset_to_state": [0.0, -0.08, 0.0, 0.0], "goal": [0.3, 0.3]})
    for _ in range(5):
        _, _, _, _, info = env.step(np.array([0.0, 1.0]))
    assert info["solver_converged"] and info["solver_iterations"] >= 1 and info["solver_residual"] < 1e-9
    force = info["contact_forces"][0]
    assert force[1] > 0.5 and abs(force[0]) < 1e-9  # pushed up, about k_a u / 2 = 1 N


def test_actions_outside_the_box_are_clipped():
    a, b = gym.make("logpush_env/PushBox-v0"), gym.make("logpush_env/PushBox-v0")
    a.reset(seed=3)
    b.reset(seed=3)
    np.testing.assert_array_equal(a.step(np.array([5.0, -7.0]))[0], b.step(np.array([1.0, -1.0]))[0])


def test_rendering_draws_the_scene():
    env = gym.make("logpush_env/PushT-v0", render_mode="rgb_array", draw_forces=True)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 4  # background, block, goal, pusher
    pixels = gym.make("logpush_env/PushT-v0", obs_type="pixels").reset(seed=0)[0]
    assert pixels.shape == (96, 96, 3)


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [1.0, -np.inf]])
def test_non_finite_actions_are_refused(bad):
    env = gym.make("logpush_env/PushT-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.unwrapped.step(np.array(bad))
    assert np.all(np.isfinite(env.unwrapped.q))


def test_wrong_action_shape_is_refused():
    env = gym.make("logpush_env/PushT-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.unwrapped.step(np.zeros(3))


@pytest.mark.parametrize("rho", [0.0, -1e-3, float("nan"), float("inf"), "abc"])
def test_bad_rho_is_refused_everywhere(rho):
    with pytest.raises(ValueError, match="rho"):
        gym.make("logpush_env/PushT-v0", rho=rho)
    env = gym.make("logpush_env/PushT-v0")
    with pytest.raises(ValueError, match="rho"):
        env.unwrapped.set_rho(rho)
    with pytest.raises(ValueError, match="rho"):
        env.reset(options={"rho": rho})


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"obs_type": "rgb"}, "obs_type 'rgb'"),
        ({"reward_type": "sparse"}, "reward_type 'sparse'"),
        ({"render_mode": "ansi"}, "render_mode 'ansi'"),
        ({"success_threshold": 1.5}, "success_threshold"),
    ],
)
def test_unknown_keywords_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("logpush_env/PushT-v0", **kwargs)


def test_bad_reset_options_are_refused():
    env = gym.make("logpush_env/PushT-v0")
    with pytest.raises(ValueError, match="teleport"):
        env.reset(options={"teleport": True})
    with pytest.raises(ValueError, match=r"shape \(5,\)"):
        env.reset(options={"reset_to_state": [0.0, 0.0, 0.0, 0.0]})
    with pytest.raises(ValueError, match="finite"):
        env.reset(options={"reset_to_state": [0.0, 0.0, np.nan, 0.0, 0.0]})
    with pytest.raises(ValueError, match="goal"):
        env.reset(options={"goal": [0.0, 0.0]})
    norot = gym.make("logpush_env/PushTNoRot-v0")
    with pytest.raises(ValueError, match="fixed angle"):
        norot.reset(options={"goal": [0.0, 0.0, 0.1]})


def test_bad_model_parameters_are_refused():
    with pytest.raises(ValueError, match="h must be"):
        logpush_env.preset("pusht", h=-0.1)
    with pytest.raises(ValueError, match="unknown parameter"):
        logpush_env.preset("pusht", stiffness=3.0)
    with pytest.raises(ValueError, match="unknown preset 'hex'"):
        logpush_env.preset("hex")


def test_progress_reward_is_the_decrease_of_the_distance_to_go():
    from logpush_env.functional import LENGTH_SCALE

    env = gym.make("logpush_env/PushBox-v0", reward_type="progress")
    env.reset(seed=0, options={"reset_to_state": [0.3, 0.3, -0.1, 0.0], "goal": [0.1, 0.0]})
    _, still, *_ = env.step(np.zeros(2))
    assert abs(still) < 1e-4  # nothing moves: (almost) nothing earned
    env.reset(seed=0, options={"reset_to_state": [-0.18, 0.0, -0.1, 0.0], "goal": [0.1, 0.0]})
    rewards, infos = [], []
    for _ in range(10):
        _, r, _, _, info = env.step(np.array([1.0, 0.0]))  # push the box straight at the goal
        rewards.append(r)
        infos.append(info)
    assert all(r > 0 for r in rewards)
    travelled = 0.2 - infos[-1]["pos_error"]
    assert sum(rewards) == pytest.approx(travelled / LENGTH_SCALE + 0.2 * 0.005 / LENGTH_SCALE, abs=0.02)


def test_human_render_mode_draws_into_a_matplotlib_window():
    import matplotlib

    matplotlib.use("Agg")  # no screen here: the window is drawn off-screen
    env = gym.make("logpush_env/PushBox-v0", render_mode="human")
    env.reset(seed=0)
    env.step(np.zeros(2))
    image = env.unwrapped._image.get_array()
    assert image.shape == (512, 512, 3)
    env.close()
    assert env.unwrapped._window is None
