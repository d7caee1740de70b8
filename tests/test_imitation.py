"""Behaviour cloning with action chunks: trains, saves, loads, acts; bad input."""
import json

import gymnasium as gym
import numpy as np
import pytest
import torch

pytest.importorskip("zarr")

from agents.imitation.datasets import ZarrWriter, episode_arrays, full_state  # noqa: E402
from agents.evaluation.evaluate import run_suite  # noqa: E402
from agents.imitation.bc import BCAgent, chunk_targets, is_bc_model, observations, train_bc  # noqa: E402
from agents.evaluation.suites import get_suite  # noqa: E402
from logpush_env.scripted import push_actions, push_start  # noqa: E402

# one xdist worker runs this module (--dist loadgroup): its module fixtures and compiles are made once
pytestmark = pytest.mark.xdist_group("imitation")

BOX = "logpush_env/PushBox-v0"
STEPS = 25


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Two scripted straight pushes of the box (full speed along +y) as a replay buffer, with frames."""
    env = gym.make(BOX, rho=1e-6).unwrapped
    path = tmp_path_factory.mktemp("scripted") / "demos.zarr"
    writer = ZarrWriter(path, {"env_id": BOX, "rho": 1e-6}, images=True)
    for seed, block in enumerate([(0.0, -0.2), (0.1, -0.15)]):
        env.reset(options={"reset_to_state": push_start(env.params, block=block)})
        qs, actions = [env.q], push_actions(0.0, STEPS)
        for a in actions:
            env.step(a)
            qs.append(env.q)
        writer.append(episode_arrays(env.params, np.array(qs), actions, env.goal, images=True), seed=seed,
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
    from agents.imitation.datasets import read_zarr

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
    run = train_bc(dataset, tmp_path, chunk=4, execute=4, hidden=(32,), epochs=20, batch_size=16, predict="target",
                   episodes=1, progress=False)
    assert run["episodes"] == 1 and run["dataset_planning_time_s"] == 1.5  # the first episode's planning only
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
    (dict(episodes=3), "episodes must be an integer in"),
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
    with pytest.raises(ValueError, match=r"state observation must have shape \(4,\)"):
        BCAgent.load(trained[0]).act(np.zeros(6))


# --- pixels -----------------------------------------------------------------------------
def test_env_frames_are_the_dataset_frames_and_the_pusher_is_read_from_them(dataset):
    from agents.imitation.datasets import read_zarr
    from agents.rl.pixel_encoder import pusher_from_frames

    data = read_zarr(dataset)
    env = gym.make(BOX, rho=1e-6, obs_type="pixels").unwrapped
    frame, _ = env.reset(options={"reset_to_state": data.data["state"][7, :4], "goal": data.meta["goal"][0]})
    np.testing.assert_array_equal(frame, data.data["img"][7])
    pusher = pusher_from_frames(torch.from_numpy(data.data["img"]), env.params.workspace).numpy()
    assert np.max(np.linalg.norm(pusher - data.data["state"][:, :2], axis=1)) < 1e-3  # m; pixels are 8.3 mm


@pytest.fixture(scope="module")
def pixel_model(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("bc_pixels")
    return out, train_bc(dataset, out, obs_type="pixels", chunk=4, execute=2, hidden=(16,), epochs=2, batch_size=25,
                         progress=False)


def test_pixel_bc_trains_saves_loads_and_acts(dataset, pixel_model):
    from agents.imitation.datasets import read_zarr
    from agents.rl.pixel_encoder import pusher_from_frames

    out, run = pixel_model
    assert run["obs_type"] == "pixels" and run["samples"] == 2 * STEPS and np.isfinite(run["final_loss"])
    agent = BCAgent.load(out)
    assert agent.obs_type == "pixels"
    frames = read_zarr(dataset).data["img"][:3]
    agent.reset()
    actions = agent.act(frames)
    with torch.no_grad():
        chunk = agent.policy(torch.from_numpy(frames)).numpy()
    pusher = pusher_from_frames(torch.from_numpy(frames), agent.policy.workspace).numpy()
    expected = np.clip((agent.target[0] * chunk[:, 0] - pusher) / agent.target[1], -1, 1)
    np.testing.assert_allclose(actions, expected, rtol=0, atol=1e-6)
    assert agent.act(frames[0]).shape == (2,) and agent.act(frames[0]).dtype.kind == "f"
    with pytest.raises(ValueError, match="pixels observation must have shape"):
        agent.act(np.zeros(4))


def test_bad_obs_type(dataset, tmp_path):
    with pytest.raises(ValueError, match="obs_type 'rgb'"):
        train_bc(dataset, tmp_path, obs_type="rgb", progress=False)
    with pytest.raises(ValueError, match="obs_noise"):
        train_bc(dataset, tmp_path, obs_type="pixels", obs_noise=0.01, progress=False)


# --- DAgger -----------------------------------------------------------------------------
TINY_PLANNER = dict(horizon=6, iterations=1, final_iterations=2)  # an iLQR expert that compiles and runs fast


@pytest.fixture(scope="module")
def dagger_run(dataset, tmp_path_factory):
    from agents.imitation.dagger import dagger

    base = tmp_path_factory.mktemp("bc_targets")
    train_bc(dataset, base, chunk=4, execute=2, hidden=(32,), epochs=20, batch_size=16, progress=False)
    out = tmp_path_factory.mktemp("dagger")
    summary = dagger(base, dataset, out, rounds=1, episodes=2, max_steps=5, eval_tasks=0, epochs=1, batch=1,
                     planner=TINY_PLANNER, progress=False)
    return out, summary


def test_a_dagger_round_adds_the_visited_states_with_planner_labels(dataset, dagger_run):
    from agents.imitation.datasets import config_of, targets
    from agents.evaluation.suites import get_suite
    from planners import make_controller

    out, summary = dagger_run
    samples = np.load(out / "samples.npz")
    states, labels = samples["states"], samples["labels"]
    assert states.shape == (2 * 5, 5) and labels.shape == (2 * 5, 4, 2)  # 2 rollouts of 5 steps, no success
    history = summary["dagger"]["history"]
    assert history[1]["new_samples"] == 10 and summary["samples"] == 2 * STEPS + 10
    assert json.loads((out / "run.json").read_text())["samples"] == 2 * STEPS + 10
    assert BCAgent.load(out).act(np.zeros(4)).shape == (2,)  # the round's model loads and acts
    env = gym.make(BOX, rho=1e-6).unwrapped
    seeds = get_suite("box/demos", 2).seeds
    for k, seed in enumerate(seeds):  # the lockstep rollouts start at the demos split's first tasks
        env.reset(seed=seed)
        np.testing.assert_allclose(states[k, :4], env.q, rtol=0, atol=1e-12)
    # the label of a visited state is what the iLQR controller, started fresh there, commands
    q = config_of(env.params, states[2:3])[0]  # episode 0 after one step
    env.reset(options={"reset_to_state": q})
    controller = make_controller("ilqr", env, **TINY_PLANNER)
    controller.reset()
    commanded = []
    for _ in range(4):
        action = controller.act()
        commanded.append(targets(env.params, env.q[None], action[None])[0])
        env.step(action)
    np.testing.assert_allclose(labels[2] * env.params.workspace, commanded, rtol=0, atol=1e-6)


@pytest.mark.parametrize("settings, match", [
    (dict(rounds=0), "rounds"),
    (dict(beta=-0.1), "beta"),
    (dict(decay=0.0), "decay"),
    (dict(noise=-0.1), "noise"),
    (dict(episodes=2.5), "episodes"),
    (dict(horizon=3), "unknown DAgger setting"),
])
def test_dagger_bad_settings(dataset, tmp_path, settings, match):
    from agents.imitation.dagger import dagger

    with pytest.raises(ValueError, match=match):
        dagger(tmp_path, dataset, tmp_path / "out", progress=False, **settings)


def test_expert_chunks_longer_than_the_horizon_are_refused():
    from agents.imitation.dagger import expert_chunks
    from planners.ilqr import ILQROptions

    env = gym.make(BOX).unwrapped
    with pytest.raises(ValueError, match="chunk"):
        expert_chunks(env.params, np.zeros((1, 4)), np.zeros(3), 8, options=ILQROptions(horizon=6))
