"""The native vector env against single envs, step for step, autoreset included."""
import gymnasium as gym
import numpy as np
import pytest

import logpush_env
from logpush_env.vector_env import LogPushVectorEnv


@pytest.mark.parametrize("env_id", list(logpush_env.ENV_IDS))
def test_vector_env_matches_single_envs_step_for_step(env_id):
    n = 3
    native = gym.make_vec(env_id, num_envs=n, max_episode_steps=40)
    assert isinstance(native, LogPushVectorEnv)
    reference = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", max_episode_steps=40)
    obs_a, info_a = native.reset(seed=11)
    obs_b, info_b = reference.reset(seed=11)
    np.testing.assert_allclose(obs_a, obs_b, atol=1e-6)
    np.testing.assert_allclose(info_a["coverage"], info_b["coverage"], atol=1e-9)
    rng = np.random.default_rng(0)
    ended = 0
    for t in range(100):  # 40-step episodes: two autoresets per copy
        actions = rng.uniform(-1, 1, (n, 2))
        a = native.step(actions)
        b = reference.step(actions)
        np.testing.assert_allclose(a[0], b[0], atol=1e-6, err_msg=f"obs at step {t}")
        np.testing.assert_allclose(a[1], b[1], atol=1e-9, err_msg=f"reward at step {t}")
        np.testing.assert_array_equal(a[2], b[2])
        np.testing.assert_array_equal(a[3], b[3])
        for key in ("coverage", "pos_error", "angle_error", "is_success"):
            np.testing.assert_allclose(a[4][key], b[4][key], atol=1e-9, err_msg=key)
        ended += int(a[2].sum() + a[3].sum())
    assert ended >= 2 * n


def test_vector_env_spaces_and_rho():
    env = gym.make_vec("logpush_env/PushT-v0", num_envs=5, rho=1e-3)
    obs, info = env.reset(seed=0)
    assert obs.shape == (5, 6) and env.action_space.shape == (5, 2)
    assert env.observation_space.contains(obs)
    assert np.all(info["rho"] == 1e-3)
    env.unwrapped.set_rho(1e-5)
    *_, info = env.step(np.zeros((5, 2)))
    assert np.all(info["rho"] == 1e-5)


def test_vector_env_refuses_bad_input():
    env = gym.make_vec("logpush_env/PushT-v0", num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        env.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec("logpush_env/PushT-v0", num_envs=0)
    with pytest.raises(ValueError, match="obs_type"):
        gym.make_vec("logpush_env/PushT-v0", num_envs=2, obs_type="pixels")
