"""The compiled learners' env on the hard suite (``GymnaxPushEnv(hard_kind=...)``): it steps as
``gym.make("logpush_env/PushTHard-v0")`` from the same task, resets only to the tasks of its
bank (training seeds, disjoint from the splits'), and the per-kind suites and their
evaluation's batches (``run_suite`` on ``hard_<kind>/<split>``) start as the Gymnasium env.
The wall kind (fewest contact rows) keeps the compiles cheap."""
import gymnasium as gym
import jax
import numpy as np
import pytest

from agents.evaluation.evaluate import hard_batch
from agents.evaluation.suites import SPLIT_SEEDS, get_suite, standard_suite
from logpush_env.gymnax_env import GymnaxPushEnv, hard_bank, hard_training_seeds
from logpush_env.hard_tasks import KINDS, kind_of, make_task
from logpush_env.registration import HARD_ID

BANK = 6  # a small bank: drawing it is cheap


@pytest.fixture(scope="module")
def wall_env():
    return GymnaxPushEnv(hard_kind="wall", n_hard_tasks=BANK)  # the wall kind: the fewest contact rows, the cheapest compile


def test_hard_gymnax_env_steps_as_the_gymnasium_hard_env(wall_env):
    env = wall_env
    seed = get_suite("hard_wall/test", 1).seeds[0]
    gym_env = gym.make(HARD_ID)
    obs, info = gym_env.reset(seed=seed)
    task = gym_env.unwrapped.task
    state = env.start(task.q0, task.goal)
    params = env.default_params
    assert env.model == task.params and env.n_obs == obs.shape[0] == 10  # the goal observed
    np.testing.assert_allclose(np.asarray(env.get_obs(state, params)), obs, atol=1e-6)
    step = jax.jit(env.step_env)
    actions = np.random.default_rng(0).uniform(-1, 1, (8, 2))
    for action in actions:
        obs, reward, terminated, _, info = gym_env.step(action)
        mine, state, my_reward, done, my_info = step(jax.random.PRNGKey(0), state, action, params)
        np.testing.assert_allclose(np.asarray(mine), obs, atol=1e-5)
        np.testing.assert_allclose(np.asarray(state.physics.q), gym_env.unwrapped.q, atol=1e-9)
        assert float(my_reward) == pytest.approx(reward, abs=1e-5)
        assert float(my_info["coverage"]) == pytest.approx(info["coverage"], abs=1e-9)
        assert bool(done) == terminated


def test_hard_gymnax_env_resets_to_the_tasks_of_its_bank(wall_env):
    env = wall_env
    params = env.default_params
    q0, goal = hard_bank("wall", BANK)
    seeds = hard_training_seeds("wall", BANK)
    assert all(kind_of(s) == "wall" for s in seeds) and max(seeds) < min(SPLIT_SEEDS.values())
    np.testing.assert_array_equal(q0[2], make_task(seeds[2]).q0)
    reset = jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))  # one compile, not one per operation
    _, states = reset(jax.random.split(jax.random.PRNGKey(1), 32), params)
    q, g = np.asarray(states.physics.q), np.asarray(states.physics.goal)
    match = [np.flatnonzero(np.all(q0 == qi, axis=1) & np.all(goal == gi, axis=1)) for qi, gi in zip(q, g)]
    assert all(len(m) == 1 for m in match)
    assert len({int(m[0]) for m in match}) > 1  # not always the same task
    with pytest.raises(ValueError, match="kind"):
        GymnaxPushEnv(hard_kind="maze", n_hard_tasks=1)
    with pytest.raises(ValueError, match="T preset"):
        GymnaxPushEnv("box", hard_kind="wall", n_hard_tasks=1)


def test_per_kind_suites_split_the_hard_suite():
    for split in ("test", "validation"):
        whole = get_suite(f"hard/{split}").seeds
        parts = {kind: get_suite(f"hard_{kind}/{split}").seeds for kind in KINDS}
        assert sorted(s for seeds in parts.values() for s in seeds) == list(whole)
        assert all(kind_of(s) == kind for kind, seeds in parts.items() for s in seeds)
    assert standard_suite(HARD_ID, "test", 2, "slot") == get_suite("hard_slot/test", 2)
    assert get_suite("hard_wall/test", 2).seeds == (1_000_000, 1_000_003)
    with pytest.raises(ValueError, match="unknown suite"):
        get_suite("hard_maze/test")


def test_the_evaluation_starts_each_task_as_the_gymnasium_hard_env():
    """``run_suite``'s hard batches (``hard_batch``) start from the tasks ``gym.make(HARD_ID)``
    resets to (their steps are the kernel's, as on every suite)."""
    suite = get_suite("hard_wall/test", 2)
    env, obs = hard_batch([make_task(seed) for seed in suite.seeds])
    gym_env = gym.make(HARD_ID)
    for i, seed in enumerate(suite.seeds):
        first, _ = gym_env.reset(seed=seed)
        np.testing.assert_allclose(obs[i], first, atol=1e-7)
        np.testing.assert_array_equal(env.layout.unpack_state(np.asarray(env.states))[0][i], gym_env.unwrapped.q)
    assert env.params == gym_env.unwrapped.params and env.config == gym_env.unwrapped.config
    with pytest.raises(ValueError, match="one world"):
        hard_batch([make_task(seed) for seed in get_suite("hard/test", 2).seeds])
