"""PPO and SAC compiled with the env (rejax over ``logpush_env.gymnax_env``): the adapter
steps as the Gymnasium env does, training learns the box, resumes after a kill to the bit,
keeps the validation's best actor, and refuses bad settings by name."""
import csv
import json
import sys

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("rejax")

from agents import checkpoints  # noqa: E402
from agents.compiled_rl.train import train  # noqa: E402
from agents.evaluation.evaluate import run_suite, summarize  # noqa: E402
from agents.evaluation.runs import BEST_DIR, CHOICE_FILE, choose  # noqa: E402
from agents.evaluation.suites import standard_suite  # noqa: E402
from agents.models import load_agent  # noqa: E402
from logpush_env.gymnax_env import GymnaxPushEnv  # noqa: E402

pytestmark = pytest.mark.xdist_group("compiled_rl")  # one worker builds the box run both its tests read

BOX = "logpush_env/PushBox-v0"
TINY = dict(n_envs=8, num_steps=8, num_minibatches=2, num_epochs=1, hidden=(8,))
RUN = dict(timesteps=4 * 64, eval_freq=128, checkpoint_freq=64, n_eval_tasks=1)


@pytest.mark.parametrize("env_id,reward_type", [("logpush_env/PushT-v0", "progress"),
                                                ("logpush_env/PushTGym-v0", "dense")])
def test_adapter_steps_as_the_gymnasium_env_from_the_same_task(env_id, reward_type):
    """One validation task, the same random actions until the episode ends: the same
    observations, rewards, terminations and truncation as ``gymnasium.make``."""
    reference = gym.make(env_id, reward_type=reward_type)
    obs, _ = reference.reset(seed=standard_suite(env_id, "validation", 1).seeds[0])
    env = GymnaxPushEnv(reference.unwrapped.params.name, reward_type=reward_type)
    state = env.start(reference.unwrapped.q, reference.unwrapped.goal)
    step = jax.jit(env.step_env)
    np.testing.assert_allclose(env.get_obs(state), obs, rtol=1e-6, atol=1e-7)
    actions = np.random.default_rng(0).uniform(-1, 1, (400, 2))
    for t, action in enumerate(actions):
        obs, reward, terminated, truncated, _ = reference.step(action)
        got, state, got_reward, done, info = step(jax.random.PRNGKey(t), state, jnp.asarray(action), env.default_params)
        np.testing.assert_allclose(state.physics.q, reference.unwrapped.q, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got, obs, rtol=1e-6, atol=1e-6)
        assert float(got_reward) == pytest.approx(reward, rel=1e-5, abs=1e-6)
        assert (bool(info["terminated"]), bool(info["truncated"]), bool(done)) == (terminated, truncated,
                                                                                   terminated or truncated)
        if terminated or truncated:
            break
    assert truncated and t + 1 == env.max_episode_steps  # random pushes do not finish the task


def test_adapter_resets_after_an_episode_and_draws_each_episodes_parameters():
    env = GymnaxPushEnv("pusht", max_episode_steps=3, randomise={"k_a": (0.5, 2.0), "com_x": (-0.01, 0.01)})
    params = env.default_params
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    first = np.asarray(state.values)
    for t in range(3):
        obs, state, _, done, _ = env.step(jax.random.PRNGKey(t + 1), state, jnp.zeros(2), params)
    assert bool(done) and int(state.time) == 0  # gymnax's autoreset: a fresh episode
    assert not np.allclose(np.asarray(state.values), first)
    draws = np.stack([env.draw_values(k) for k in jax.random.split(jax.random.PRNGKey(1), 256)])
    assert np.all(draws >= [0.5, -0.01]) and np.all(draws <= [2.0, 0.01])
    assert obs.dtype == jnp.float32


def test_adapter_refuses_bad_options_by_name():
    for kwargs, words in [(dict(preset="ball"), "'ball'"), (dict(reward_type="fast"), "'fast'"),
                          (dict(rho=0.0), "rho"), (dict(randomise={"mass2": (1, 2)}), "mass2"),
                          (dict(max_episode_steps=0), "max_episode_steps")]:
        with pytest.raises(ValueError, match=words):
            GymnaxPushEnv(**kwargs)


@pytest.fixture(scope="module")
def box_run(tmp_path_factory):
    """A compiled PPO trained on the box (200k env steps, 64 x 64 networks, 10 epochs of 16
    minibatches of 256 copies x 16 steps, learning rate 2e-3, rejax's initial action std 1 for
    exploration; about 12 s): its folder."""
    out = tmp_path_factory.mktemp("compiled") / "box_ppo"
    train("ppo", BOX, 200_000, out, seed=2, eval_freq=50_000, n_eval_tasks=32, progress=False,
          overrides=dict(hidden=(64, 64), num_epochs=10, num_minibatches=16, log_std_init=0.0, num_steps=16,
                         learning_rate=2e-3))
    return out


def test_a_short_compiled_ppo_learns_the_box(box_run):
    run = json.loads((box_run / "run.json").read_text())
    assert run["backend"] == "rejax" and run["env_steps"] >= 200_000
    curve = [float(r["success_rate"]) for r in csv.DictReader(open(box_run / "evaluations.csv"))]
    # from about none to a share: seeds 0, 1 and 2 of this run reached 0.25, 1.00 and 0.78 at its
    # last evaluation (0.00, 0.41 and 0.00 at the first), 0.28, 1.00 and 0.84 on the test tasks (this test runs seed 2)
    assert len(curve) == 4 and max(curve) >= 0.25 and curve[0] < 0.1
    test = summarize(run_suite(load_agent(box_run), standard_suite(BOX, "test", 32)))
    assert test["success_rate"] >= 0.5  # tasks it was neither trained nor chosen on


def test_the_chosen_actor_is_the_best_validation_score(box_run):
    choice = json.loads((box_run / BEST_DIR / CHOICE_FILE).read_text())
    assert choice["chosen"] == choice["curve"][choose(choice["curve"])]
    agent = load_agent(box_run)
    assert agent.iterate == "best"
    suite = standard_suite(BOX, "validation", 32)
    assert summarize(run_suite(agent, suite))["success_rate"] == choice["chosen"]["success_rate"]


def test_compiled_training_killed_at_random_moments_resumes_to_the_same_actor_to_the_bit(tmp_path,
                                                                                         kill_and_rerun):
    settings = dict(overrides=TINY, seed=2, eval_freq=RUN["eval_freq"], checkpoint_freq=RUN["checkpoint_freq"],
                    n_eval_tasks=RUN["n_eval_tasks"], progress=False)
    whole = tmp_path / "whole"
    train("ppo", BOX, RUN["timesteps"], whole, **settings)
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "logpush_env.cli", "train", "--algo", "ppo", "--backend", "rejax", "--env", BOX,
            "--seed", "2", "--timesteps", str(RUN["timesteps"]), "--eval-freq", str(RUN["eval_freq"]),
            "--checkpoint-freq", str(RUN["checkpoint_freq"]), "--eval-tasks", str(RUN["n_eval_tasks"]),
            "--out", str(out), "--no-progress"] + [a for k, v in TINY.items() for a in ("--hp", f"{k}={v!r}")]
    assert kill_and_rerun(argv, out / checkpoints.CHECKPOINT_FILE, 1, seed=4) >= 1
    summary = train("ppo", BOX, RUN["timesteps"], out, **settings)
    assert summary["env_steps"] == RUN["timesteps"]
    for name in ("actor.msgpack", f"{BEST_DIR}/actor.msgpack", "normalizer.npz"):
        assert (out / name).read_bytes() == (whole / name).read_bytes(), name
    rows = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in csv.DictReader(open(out / "evaluations.csv"))]
    assert rows == [{k: v for k, v in r.items() if k != "wall_time_s"}
                    for r in csv.DictReader(open(whole / "evaluations.csv"))]


def test_a_compiled_sac_trains_and_acts(tmp_path):
    hp = dict(n_envs=8, hidden=(8,), fill_buffer=32, batch_size=16, buffer_size=1024, num_epochs=1)
    summary = train("sac", BOX, 128, tmp_path / "sac", overrides=hp, eval_freq=128, n_eval_tasks=1, progress=False)
    agent = load_agent(tmp_path / "sac")
    action = agent.act(np.zeros((3, 4), np.float32))
    assert summary["backend"] == "rejax" and action.shape == (3, 2) and np.all(np.abs(action) <= 1)


def test_bad_compiled_settings_are_refused_by_name(cli_error, tmp_path):
    for hp, words in [("num_minibatches=3", "num_minibatches"), ("activation='sine'", "'sine'"),
                      ("clip_range=0.1", "clip_range"), ("reward_type='fast'", "'fast'"),
                      ("log_std_init='low'", "log_std_init")]:
        error = cli_error(["train", "--algo", "ppo", "--backend", "rejax", "--env", BOX, "--timesteps", "64",
                           "--out", str(tmp_path / "x"), "--hp", hp])
        assert words in error, error
    assert "--backend rejax trains --algo ppo or sac" in cli_error(
        ["train", "--algo", "tqc", "--backend", "rejax", "--env", BOX, "--timesteps", "64", "--out", str(tmp_path)])


def test_the_replay_buffer_samples_stored_transitions_uniformly():
    from rejax.buffers import Minibatch

    from agents.compiled_rl.agent import UniformReplayBuffer

    size, stored = 1000, 10
    data = Minibatch(obs=jnp.zeros((size, 1)), action=jnp.zeros((size, 1)), reward=jnp.full(size, -1.0),
                     done=jnp.zeros(size, bool), next_obs=jnp.zeros((size, 1)))
    buffer = UniformReplayBuffer(size=size, data=data, index=0, full=False)
    batch = data._replace(reward=jnp.arange(stored, dtype=jnp.float64))
    buffer = buffer.extend(jax.tree.map(lambda a: a[:stored], batch))
    rewards = np.asarray(buffer.sample(5000, jax.random.PRNGKey(0)).reward)
    counts = np.bincount(rewards.astype(int), minlength=stored)
    assert rewards.min() >= 0 and len(counts) == stored  # never an empty slot
    assert np.all(np.abs(counts - 500) < 5 * np.sqrt(500 * 0.9))  # binomial(5000, 1/10), 5 sigma
