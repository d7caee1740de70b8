"""SHAC on the hard suite (``--env logpush_env/PushTHard-v0 --hp kind=...``): its copies start
and reset only to the tasks of the compiled PPO's bank (``gymnax_env.hard_bank``), its rollout
steps as ``gym.make("logpush_env/PushTHard-v0")`` from the same task with the same actions, and
a tiny run stores a model that ``load_agent`` loads and ``evaluate_model`` runs on the kind's
test split by default.  One tiny run of the wall kind (the fewest contact rows: the cheapest
compile) is shared; its spec equals the run's, so the tests reuse the run's compiles."""
import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import logpush_env  # noqa: F401  (float64)
from agents.evaluation.suites import get_suite
from agents.first_order.hyperparams import hyperparams
from agents.first_order.iteration import Spec, init_state, iteration
from agents.first_order.train import train
from agents.models import evaluate_model, load_agent
from logpush_env.gymnax_env import hard_bank, hard_training_seeds
from logpush_env.params import preset
from logpush_env.registration import HARD_ID, MAX_EPISODE_STEPS

pytestmark = pytest.mark.xdist_group("first_order_hard")  # one worker trains the run the module's tests read

BANK = 6  # training tasks: a small bank is cheap to draw
TINY = dict(n_envs=4, window=4, hidden=(8,), critic_hidden=(8,), critic_iters=1, critic_batches=2,
            log_std_init=-2.0, kind="wall", train_tasks=BANK)


@pytest.fixture(scope="module")
def spec():
    """The tiny run's spec (equal to the one ``train`` builds: its compiles are shared)."""
    return Spec.create(preset("pusht"), "shac", hyperparams(HARD_ID, TINY), MAX_EPISODE_STEPS)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One iteration of SHAC on the wall kind, validated on 2 tasks: (out dir, summary)."""
    out = tmp_path_factory.mktemp("hard_shac")
    return out, train("shac", HARD_ID, TINY["n_envs"] * TINY["window"], out, overrides=TINY, n_eval_tasks=2,
                      progress=False)


def bank_rows(q, goal):
    """The bank row of each copy's start q (N, nq) and goal (N, 3) (a test failure where none matches)."""
    q0, goals = hard_bank("wall", BANK)
    rows = [np.flatnonzero(np.all(q0 == qi, axis=1) & np.all(goals == gi, axis=1)) for qi, gi in zip(q, goal)]
    assert all(len(r) == 1 for r in rows), "a task that is not one of the bank's"
    return [int(r[0]) for r in rows]


def test_the_copies_start_and_reset_only_to_the_tasks_of_the_bank(spec, run):
    assert spec.params.walls and spec.config.random_goal and spec.bank == ("wall", BANK)
    state = init_state(spec, jnp.asarray(0))
    first = bank_rows(np.asarray(state.env.q), np.asarray(state.env.goal))
    ending = state._replace(elapsed=jnp.full(spec.n_envs, MAX_EPISODE_STEPS - spec.window, jnp.int32))
    env = iteration(spec, ending, jnp.asarray(spec.params.rho))[0].env  # every copy truncated at the last step
    again = bank_rows(np.asarray(env.q), np.asarray(env.goal))
    np.testing.assert_array_equal(np.asarray(env.sigma), 0.0)  # fresh episodes
    assert len(set(first + again)) > 1  # not always the same task
    assert max(hard_training_seeds("wall", BANK)) < min(get_suite("hard_wall/validation").seeds)


def test_the_rollout_steps_as_the_gymnasium_hard_env(spec, run):
    """The iteration's window from its first tasks against the Gymnasium hard env reset to the
    same training task's seed, with the same actions (the actor's, from its noise)."""
    state = init_state(spec, jnp.asarray(0))
    copy = 0
    row = bank_rows(np.asarray(state.env.q), np.asarray(state.env.goal))[copy]
    gym_env = gym.make(HARD_ID)
    obs, _ = gym_env.reset(seed=hard_training_seeds("wall", BANK)[row])
    assert gym_env.unwrapped.task.params == spec.params and obs.shape == (10,)  # the kind's world, the goal observed
    end = iteration(spec, state, jnp.asarray(gym_env.unwrapped.params.rho))[0].env
    noise = jax.random.normal(jax.random.split(state.key, 3)[1], (spec.window, spec.n_envs, 2))
    for t in range(spec.window):
        action = np.asarray(state.actor.sample(state.norm(jnp.asarray(obs, jnp.float64)[None]), noise[t, copy:copy + 1],
                                               spec.stochastic))[0]
        obs, _, terminated, truncated, _ = gym_env.step(action)
        assert not (terminated or truncated)
    np.testing.assert_allclose(np.asarray(end.q[copy]), gym_env.unwrapped.q, atol=1e-9)


def test_the_stored_model_loads_and_evaluates_on_the_kinds_test_split(run, tmp_path):
    out, summary = run
    assert summary["eval_suite"] == "hard_wall/validation" and summary["hard_kind"] == "wall"
    agent = load_agent(out)
    assert (agent.env_id, agent.hard_kind, agent.iterate) == (HARD_ID, "wall", "best")
    obs, _ = gym.make(HARD_ID).reset(seed=get_suite("hard_wall/test", 1).seeds[0])
    assert np.all(np.abs(agent.act(obs)) <= 1.0) and agent.act(obs).shape == (2,)
    result = evaluate_model(out, n_tasks=2, out=tmp_path, progress=False)  # `logpush evaluate --model`'s default
    assert result["suite"] == "hard_wall/test" and result["n_tasks"] == 2


def test_an_unknown_kind_is_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="unknown hard task kind 'maze'"):
        train("shac", HARD_ID, 16, tmp_path, overrides={**TINY, "kind": "maze"}, progress=False)
    with pytest.raises(ValueError, match=r"\['kind'\]"):  # a kind belongs to the hard env only
        hyperparams("logpush_env/PushT-v0", {"kind": "wall"})
