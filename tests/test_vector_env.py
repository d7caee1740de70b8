"""The native vector env against single envs, step for step, autoreset included."""
import gymnasium as gym
import numpy as np
import pytest

import logpush_env
from logpush_env.vector_env import LogPushVectorEnv, copy_of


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


@pytest.mark.parametrize("obs_type", ["pixels", "environment_state_agent_pos"])
def test_every_observation_type_matches_single_envs_through_autoresets(obs_type):
    n = 2
    native = gym.make_vec("logpush_env/PushT-v0", num_envs=n, obs_type=obs_type, max_episode_steps=15)
    reference = gym.make_vec("logpush_env/PushT-v0", num_envs=n, vectorization_mode="sync", obs_type=obs_type,
                             max_episode_steps=15)
    assert native.observation_space == reference.observation_space
    seeds = [5, None]  # a list of per-copy seeds, None drawn at random
    obs_a, _ = native.reset(seed=seeds)
    obs_b, _ = reference.reset(seed=[5, 123])
    assert native.observation_space.contains(obs_a)
    first = lambda obs: obs[0] if obs_type == "pixels" else {k: v[0] for k, v in obs.items()}  # noqa: E731
    np.testing.assert_equal(first(obs_a), first(obs_b))
    native.reset(seed=[5, 123])
    rng = np.random.default_rng(1)
    for t in range(35):  # two autoresets per copy
        actions = rng.uniform(-1, 1, (n, 2))
        a, b = native.step(actions)[0], reference.step(actions)[0]
        if obs_type == "pixels":
            assert a.dtype == np.uint8 and a.shape == (n, 96, 96, 3)
            assert np.abs(a.astype(int) - b.astype(int)).max() <= 1, f"frames differ at step {t}"
        else:
            for key in a:
                np.testing.assert_allclose(a[key], b[key], atol=1e-9, err_msg=f"{key} at step {t}")


def test_a_list_of_seeds_gives_each_copy_its_own_task():
    env = gym.make_vec("logpush_env/PushBox-v0", num_envs=3)
    obs, _ = env.reset(seed=[7, 3, 7])
    single = gym.make("logpush_env/PushBox-v0")
    np.testing.assert_allclose(obs[1], single.reset(seed=3)[0], atol=1e-7)
    np.testing.assert_allclose(obs[0], obs[2])
    assert not np.allclose(obs[0], obs[1])
    again, _ = env.reset(seed=7)  # an int: copy i gets 7 + i
    np.testing.assert_allclose(again[0], obs[0])
    np.testing.assert_allclose(again[1], single.reset(seed=8)[0], atol=1e-7)


def test_vector_env_spaces_and_rho():
    env = gym.make_vec("logpush_env/PushT-v0", num_envs=3, rho=1e-3)  # the copies of the test above: one compile
    obs, info = env.reset(seed=0)
    assert obs.shape == (3, 6) and env.action_space.shape == (3, 2)
    assert env.observation_space.contains(obs)
    assert np.all(info["rho"] == 1e-3)
    env.unwrapped.set_rho(1e-5)
    *_, info = env.step(np.zeros((3, 2)))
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
    with pytest.raises(ValueError, match="obs_type 'bogus'"):
        gym.make_vec("logpush_env/PushT-v0", num_envs=2, obs_type="bogus")
    for bad in ([1, 2, 3], [1, -2], [1, 2.5], "12"):
        with pytest.raises(ValueError, match="per-copy seeds"):
            env.reset(seed=bad)


@pytest.mark.parametrize("obs_type", ["pixels", "environment_state_agent_pos"])
def test_sb3_adapter_serves_every_observation_type(obs_type):
    from agents.rl.vec_env import LogPushSB3VecEnv

    env = LogPushSB3VecEnv("logpush_env/PushT-v0", 2, seed=5, obs_type=obs_type, max_episode_steps=3)
    native = gym.make_vec("logpush_env/PushT-v0", num_envs=2, obs_type=obs_type, max_episode_steps=3)
    obs = env.reset()
    expected, _ = native.reset(seed=5)
    assert env.observation_space.contains(copy_of(obs, 0))
    np.testing.assert_equal(obs, expected)
    for _ in range(3):
        obs, _, dones, infos = env.step(np.zeros((2, 2)))
    assert dones.all()  # the time limit: same-step autoreset, the last frame kept in the info
    last = native.step(np.zeros((2, 2)))[0]
    last = native.step(np.zeros((2, 2)))[0]
    last = native.step(np.zeros((2, 2)))[0]
    np.testing.assert_equal(infos[1]["terminal_observation"], copy_of(last, 1))
    np.testing.assert_equal(obs, native.step(np.zeros((2, 2)))[0])  # both start episode 2 alike
