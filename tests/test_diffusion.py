"""Diffusion policy: the loss falls, sampling is seeded, the chunk is played in order,
a trained model saves, loads and acts in the env; bad settings raise."""
import importlib.util
import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("zarr")

from agents.evaluation.evaluate import run_suite  # noqa: E402
from agents.evaluation.suites import get_suite  # noqa: E402
from agents.imitation.bc import command_action  # noqa: E402
from agents.imitation.datasets import ZarrWriter, episode_arrays, full_state  # noqa: E402
from agents.imitation.diffusion import (DiffusionAgent, chunk_labels, dp_score, edge_padded,  # noqa: E402
                                        history_index, is_diffusion_model, train_diffusion)
from logpush_env.scripted import push_actions, push_start  # noqa: E402

# one xdist worker runs this module (--dist loadgroup): its module fixtures and compiles are made once;
# diffusers is looked up, not imported, here (its import takes seconds, and only that worker needs it)
pytestmark = [pytest.mark.skipif(importlib.util.find_spec("diffusers") is None,
                                 reason="diffusers is not installed (the diffusion extra)"),
              pytest.mark.xdist_group("diffusion")]

BOX = "logpush_env/PushBox-v0"
STEPS = 20
TINY = dict(n_obs_steps=2, horizon=4, execute=3, down_dims=(32,), step_dim=16, train_steps=20, inference_steps=4,
            batch_size=16, lr=3e-3, warmup_steps=5)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Three scripted pushes of the box (full speed, three headings) as a replay buffer, with frames."""
    env = gym.make(BOX, rho=1e-6).unwrapped
    path = tmp_path_factory.mktemp("pushes") / "demos.zarr"
    writer = ZarrWriter(path, {"env_id": BOX, "rho": 1e-6}, images=True)
    for seed, (heading, block) in enumerate([(0.0, (0.0, -0.2)), (0.5, (0.1, -0.15)), (-0.5, (-0.1, -0.1))]):
        env.reset(options={"reset_to_state": push_start(env.params, block=block)})
        qs, actions = [env.q], push_actions(heading, STEPS)
        for a in actions:
            env.step(a)
            qs.append(env.q)
        writer.append(episode_arrays(env.params, np.array(qs), actions, env.goal, images=True), seed=seed,
                      goal=env.goal, final_state=full_state(env.params, np.array(qs[-1:]))[0], success=False,
                      planning_time_s=1.0)
    return writer.close()


@pytest.fixture(scope="module")
def trained(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("diffusion")
    return out, train_diffusion(dataset, out, epochs=40, progress=False, **TINY)


def test_padding_and_history_stay_within_episodes():
    targets = np.arange(12, dtype=float).reshape(2, 3, 2)
    mask = np.array([[True, True, False], [True, False, False]])
    padded = edge_padded(targets, mask)
    np.testing.assert_array_equal(padded[0], [targets[0, 0], targets[0, 1], targets[0, 1]])
    np.testing.assert_array_equal(padded[1], [targets[1, 0]] * 3)
    np.testing.assert_array_equal(history_index([3, 5], 2), [[0, 0], [0, 1], [1, 2], [3, 3], [3, 4]])
    pusher = np.array([[0.5, -0.25], [1.0, 2.0]])
    np.testing.assert_allclose(chunk_labels(padded, pusher, "relative") + pusher[:, None], padded)
    np.testing.assert_array_equal(chunk_labels(padded, pusher, "target"), padded)


def test_relative_chunks_start_where_the_pusher_is(trained):
    out, run = trained
    agent = DiffusionAgent.load(out)
    assert agent.s["predict"] == "relative"  # the default
    low, high = np.array(run["chunk_norm"]["low"]), np.array(run["chunk_norm"]["high"])
    assert low.shape == high.shape == (4, 2)  # a range per chunk step and coordinate
    step = run["u_max"] / run["workspace"]  # the longest move of one step, over the half width
    assert np.all(low[0] >= -step - 1e-6) and np.all(high[0] <= step + 1e-6)
    # pushers far from the demonstrated ones: samples are clipped to the ranges, so the first entry
    # of every planned chunk lies within one step's range of where the pusher is
    obs = np.array([[0.3, 0.3, 0.0, -0.1], [-0.3, 0.1, 0.1, 0.2], [0.0, -0.35, -0.2, 0.0]], np.float32)
    first = agent.plan(np.repeat(obs[:, None], 2, axis=1))[:, 0] - obs[:, :2] / run["workspace"]
    assert np.all(first >= low[0] - 1e-5) and np.all(first <= high[0] + 1e-5)


def test_the_noise_prediction_loss_falls_and_the_model_saves(dataset, trained):
    out, run = trained
    assert run["samples"] == 3 * STEPS and run["dataset"] == f"{dataset.parent.name}/demos.zarr"
    assert run["final_loss"] < 0.5 * run["initial_loss"]  # an untrained denoiser predicts about 0: loss about 1
    assert run["epoch_losses"][-1] < run["epoch_losses"][0]
    assert is_diffusion_model(out) and json.loads((out / "run.json").read_text())["algo"] == "diffusion"
    assert str(dataset.parent) not in (out / "run.json").read_text()  # no paths of this machine


def test_sampling_is_seeded(trained):
    out, _ = trained
    history = np.random.default_rng(0).normal(0, 0.1, (5, 2, 4)).astype(np.float32)
    a, b = DiffusionAgent.load(out, seed=3), DiffusionAgent.load(out, seed=3)
    first = a.plan(history)
    np.testing.assert_array_equal(first, b.plan(history))
    assert not np.allclose(first, a.plan(history))  # the stream goes on ...
    a.reset()
    np.testing.assert_array_equal(first, a.plan(history))  # ... and reset restarts it
    assert not np.allclose(first, DiffusionAgent.load(out, seed=4).plan(history))


def test_the_chunk_is_played_in_order_and_replanned_after_execute_steps(trained):
    out, _ = trained
    agent = DiffusionAgent.load(out)
    plans = []

    def plan(history):
        plans.append(history.copy())
        return np.random.default_rng(len(plans)).uniform(-0.5, 0.5, (len(history), 4, 2)).astype(np.float32)

    agent.plan = plan
    obs = [np.full((2, 4), 0.01 * (k + 1), np.float32) for k in range(7)]
    actions = [agent.act(o) for o in obs]
    assert len(plans) == 3  # at steps 0, 3 and 6 (execute = 3)
    np.testing.assert_array_equal(plans[0], np.stack([obs[0], obs[0]], axis=1))  # the first observation repeated
    np.testing.assert_array_equal(plans[1], np.stack([obs[2], obs[3]], axis=1))
    for k, action in enumerate(actions):
        chunk = np.random.default_rng(k // 3 + 1).uniform(-0.5, 0.5, (2, 4, 2)).astype(np.float32)
        np.testing.assert_allclose(action, command_action(chunk[:, k % 3], obs[k][:, :2], agent.target), atol=1e-6)


def test_a_trained_model_loads_and_acts_in_the_env(trained):
    out, _ = trained
    agent = DiffusionAgent.load(out)
    env = gym.make(BOX, rho=1e-6).unwrapped
    obs, _ = env.reset(options={"reset_to_state": push_start(env.params, block=(0.05, -0.18))})
    agent.reset()
    action = agent.act(obs)
    assert action.shape == (2,) and np.all(np.abs(action) <= 1)
    assert action[1] > 0.5  # every demonstration pushes forwards (+y) at full speed
    suite = get_suite("box/test", 1)
    rows = run_suite(agent, suite, rho=1e-6)
    assert len(rows) == 1 and 0 <= rows[0]["final_coverage"] <= rows[0]["max_coverage"] <= 1
    assert agent.acted_steps == 1 + rows[0]["steps"]  # one act, then the task's steps


def test_dp_score_clips_coverage_over_the_threshold():
    rows = [{"max_coverage": 0.95}, {"max_coverage": 0.99}, {"max_coverage": 0.475}]
    assert dp_score(rows) == pytest.approx(2.5 / 3)


@pytest.mark.parametrize("settings, match", [
    (dict(horizon=6, down_dims=(16, 32, 64)), "horizon"),
    (dict(horizon=4, execute=5), "execute"),
    (dict(inference_steps=200), "inference_steps"),
    (dict(down_dims=(12,)), "down_dims"),
    (dict(kernel=4), "kernel"),
    (dict(predict="velocity"), "predict"),
    (dict(epochs=0), "epochs"),
    (dict(depth=3), "unknown diffusion setting"),
])
def test_bad_settings(dataset, tmp_path, settings, match):
    with pytest.raises(ValueError, match=match):
        train_diffusion(dataset, tmp_path, progress=False, **settings)


def test_bad_obs_type_model_and_observation(dataset, trained, tmp_path):
    with pytest.raises(ValueError, match="obs_type 'rgb'"):
        train_diffusion(dataset, tmp_path, obs_type="rgb", progress=False)
    with pytest.raises(ValueError, match="run.json"):
        DiffusionAgent.load(tmp_path)
    with pytest.raises(ValueError, match="overridden"):
        DiffusionAgent.load(trained[0], horizon=8)
    with pytest.raises(ValueError, match=r"state observation must have shape \(4,\)"):
        DiffusionAgent.load(trained[0]).act(np.zeros(6))
    assert DiffusionAgent.load(trained[0], execute=1).s["execute"] == 1


@pytest.fixture(scope="module")
def pixel_trained(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("diffusion_pixels")
    return out, train_diffusion(dataset, out, obs_type="pixels", epochs=2, progress=False, **TINY)


def test_the_pixel_policy_trains_and_acts_from_frames(dataset, pixel_trained):
    import torch

    from agents.imitation.datasets import read_zarr
    from agents.imitation.frame_encoder import random_shift
    from agents.rl.pixel_encoder import pusher_from_frames

    out, run = pixel_trained
    assert run["obs_type"] == "pixels" and run["obs_norm"] is None and np.isfinite(run["final_loss"])
    agent = DiffusionAgent.load(out)
    assert agent.obs_type == "pixels"
    frames = read_zarr(dataset).data["img"][[0, STEPS, 2 * STEPS]]  # the three pushes' first frames
    history = np.repeat(frames[:, None], 2, axis=1)
    agent.reset()
    chunks = agent.plan(history)
    agent.reset()
    actions = agent.act(frames)
    pusher = pusher_from_frames(torch.from_numpy(frames), run["workspace"]).numpy()
    np.testing.assert_allclose(actions, command_action(chunks[:, 0], pusher, agent.target), atol=1e-6)
    first = chunks[:, 0] - pusher / run["workspace"]  # relative to the pusher read from the frame
    low, high = np.array(run["chunk_norm"]["low"]), np.array(run["chunk_norm"]["high"])
    assert np.all(first >= low[0] - 1e-5) and np.all(first <= high[0] + 1e-5)
    assert agent.act(frames[0]).shape == (2,)
    with pytest.raises(ValueError, match=r"pixels observation must have shape \(96, 96, 3\)"):
        agent.act(np.zeros(4))
    # the augmentation moves each image by whole pixels within the shift, edges repeated
    images = torch.arange(2 * 1 * 5 * 5, dtype=torch.float32).reshape(2, 1, 5, 5)
    shifted = random_shift(images, 2, torch.Generator().manual_seed(0))
    assert shifted.shape == images.shape
    for k in range(2):
        padded = torch.nn.functional.pad(images[k : k + 1], (2,) * 4, mode="replicate")[0, 0]
        windows = [padded[i : i + 5, j : j + 5] for i in range(5) for j in range(5)]
        assert any(torch.equal(shifted[k, 0], w) for w in windows)


def test_pixels_need_frames(tmp_path):
    env = gym.make(BOX, rho=1e-6).unwrapped
    path = tmp_path / "no_frames" / "demos.zarr"
    writer = ZarrWriter(path, {"env_id": BOX, "rho": 1e-6}, images=False)
    env.reset(options={"reset_to_state": push_start(env.params, block=(0.0, -0.2))})
    qs, actions = [env.q], push_actions(0.0, 3)
    for a in actions:
        env.step(a)
        qs.append(env.q)
    writer.append(episode_arrays(env.params, np.array(qs), actions, env.goal, images=False), seed=0, goal=env.goal,
                  final_state=full_state(env.params, np.array(qs[-1:]))[0], success=False, planning_time_s=1.0)
    with pytest.raises(ValueError, match="no data/img frames"):
        train_diffusion(writer.close(), tmp_path / "out", obs_type="pixels", progress=False)
