"""Behaviour cloning with action chunks: trains, saves, loads, acts; bad input."""
import json

import gymnasium as gym
import numpy as np
import pytest
import torch

pytest.importorskip("zarr")

from agents.datasets import EPISODE_FIELDS, ZarrWriter, episode_arrays, full_state  # noqa: E402
from agents.evaluate import run_suite  # noqa: E402
from agents.imitation import BCAgent, chunk_targets, is_bc_model, observations, train_bc  # noqa: E402
from agents.suites import get_suite  # noqa: E402
from logpush_env.scripted import push_actions, push_start  # noqa: E402

BOX = "logpush_env/PushBox-v0"
STEPS = 25


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Two scripted straight pushes of the box (full speed along +y) as a replay buffer."""
    env = gym.make(BOX, rho=1e-6).unwrapped
    path = tmp_path_factory.mktemp("scripted") / "demos.zarr"
    writer = ZarrWriter(path, {"env_id": BOX, "rho": 1e-6}, images=False)
    for seed, block in enumerate([(0.0, -0.2), (0.1, -0.15)]):
        env.reset(options={"reset_to_state": push_start(env.params, block=block)})
        qs, actions = [env.q], push_actions(0.0, STEPS)
        for a in actions:
            env.step(a)
            qs.append(env.q)
        writer.append(episode_arrays(env.params, np.array(qs), actions, env.goal, images=False), seed=seed,
                      goal=env.goal, final_state=full_state(env.params, np.array(qs[-1:]))[0], success=False,
                      planning_time_s=1.5)
    return writer.close()


@pytest.fixture(scope="module")
def trained(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("bc")
    return out, train_bc(dataset, out, chunk=4, execute=2, hidden=(32,), epochs=150, batch_size=16, lr=3e-3,
                         predict="action", progress=False)


def test_chunk_targets_shift_within_episodes_and_mask_the_padding():
    actions = np.arange(10, dtype=float).reshape(5, 2)  # episodes: steps 0-2 and 3-4
    out, mask = chunk_targets(actions, [3, 5], chunk=3)
    np.testing.assert_array_equal(out[0], actions[0:3])
    np.testing.assert_array_equal(out[1], [actions[1], actions[2], [0, 0]])
    np.testing.assert_array_equal(out[3], [actions[3], actions[4], [0, 0]])
    np.testing.assert_array_equal(out[4], [actions[4], [0, 0], [0, 0]])
    np.testing.assert_array_equal(mask, [[1, 1, 1], [1, 1, 0], [1, 0, 0], [1, 1, 0], [1, 0, 0]])


def test_observations_match_the_env(dataset):
    from agents.datasets import read_zarr

    env = gym.make("logpush_env/PushT-v0").unwrapped
    obs, _ = env.reset(seed=3)
    state = full_state(env.params, env.q[None])
    np.testing.assert_allclose(observations(env.params, state, env.goal)[0], obs, rtol=0, atol=1e-7)
    data = read_zarr(dataset, images=False)
    box = gym.make(BOX).unwrapped.params
    assert observations(box, data.data["state"], data.meta["goal"][0]).shape == (2 * STEPS, 4)


def test_bc_trains_saves_loads_and_acts(dataset, trained):
    out, run = trained
    assert run["samples"] == 2 * STEPS and run["dataset_planning_time_s"] == pytest.approx(3.0)
    assert is_bc_model(out) and json.loads((out / "run.json").read_text())["algo"] == "bc"
    assert run["final_loss"] < 0.05  # the scripted action (0, 1) is learned (an untrained net starts near 0.5)
    agent = BCAgent.load(out)
    env = gym.make(BOX, rho=1e-6).unwrapped
    obs, _ = env.reset(options={"reset_to_state": push_start(env.params, block=(0.05, -0.18))})
    agent.reset()
    with torch.no_grad():
        chunk = agent.policy(torch.from_numpy((obs - agent.mean) / agent.std)[None]).numpy()[0]
    first, second = agent.act(obs), agent.act(obs * 0 + 1)  # the second comes from the same chunk
    np.testing.assert_allclose([first, second], chunk[:2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(first, [0.0, 1.0], atol=0.15)
    assert agent.act(obs[None]).shape == (1, 2)
    rows = run_suite(agent, get_suite("box/test", 2), rho=1e-6)  # the evaluation loop's interface
    assert len(rows) == 2 and all(r["steps"] >= 1 for r in rows)


def test_predicted_targets_are_where_the_pusher_goes(dataset, tmp_path):
    """predict='target': the chunk holds commanded pusher positions; in free space the
    step's action takes the pusher there (the quasi-static pusher follows its command)."""
    train_bc(dataset, tmp_path, chunk=4, execute=4, hidden=(32,), epochs=20, batch_size=16, predict="target",
             progress=False)
    agent = BCAgent.load(tmp_path)
    env = gym.make(BOX, rho=1e-6).unwrapped
    obs, _ = env.reset(options={"reset_to_state": [0.0, -0.3, 0.2, 0.2]})  # far from the block
    agent.reset()
    action = agent.act(obs)
    with torch.no_grad():
        target = agent.target[0] * agent.policy(torch.from_numpy((obs - agent.mean) / agent.std)[None]).numpy()[0, 0]
    env.step(action)
    if np.all(np.abs(target - obs[:2]) < env.params.u_max):  # reachable in one step
        np.testing.assert_allclose(env.q[:2], target, atol=1e-6)
    else:  # the command saturates towards it
        assert np.linalg.norm(env.q[:2] - target) < np.linalg.norm(obs[:2] - target)


@pytest.mark.parametrize("settings, match", [
    (dict(predict="velocity"), "predict"),
    (dict(chunk=0), "chunk"),
    (dict(chunk=2, execute=3), "execute"),
    (dict(epochs=1.5), "epochs"),
    (dict(depth=3), "unknown BC setting"),
])
def test_bad_settings(dataset, tmp_path, settings, match):
    with pytest.raises(ValueError, match=match):
        train_bc(dataset, tmp_path, progress=False, **settings)


def test_bad_dataset_and_model(tmp_path, trained):
    with pytest.raises(ValueError, match="needs a dataset"):
        train_bc(None, tmp_path)
    with pytest.raises(ValueError, match="no dataset"):
        train_bc(tmp_path / "nothing", tmp_path)
    with pytest.raises(ValueError, match="run.json"):
        BCAgent.load(tmp_path)
    with pytest.raises(ValueError, match="observation must have 4"):
        BCAgent.load(trained[0]).act(np.zeros(6))
