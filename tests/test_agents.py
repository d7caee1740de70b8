"""The SB3 baseline: adapter, curriculum, training, evaluation, suites and the command line."""
import csv
import json
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch

import logpush_env  # noqa: F401
from logpush_env.cli import build_parser
from agents.rho_curriculum import RhoCurriculum
from agents.evaluation.evaluate import run_suite
from agents.models import SB3_ALGOS, load_agent
from agents.rl.hyperparams import ALGORITHMS, algorithm_class, hyperparams, parse_overrides
from agents.rl.policy import SB3Agent
from agents.evaluation.suites import get_suite, standard_suite
from agents.rl.train import make_training_env, train
from agents.rl.vec_env import LogPushSB3VecEnv

BOX = "logpush_env/PushBox-v0"
TINY_PPO = ["n_steps=32", "batch_size=128", "n_epochs=2"]  # 4 copies x 32 steps = 128 per update

torch.set_num_threads(1)


def run_cli(*argv):
    """``logpush`` with ``argv`` (its parser, as ``main`` builds it for the command), in this
    process: the subcommand's summary."""
    argv = [str(a) for a in argv]
    args = build_parser(argv[0]).parse_args(argv)
    return args.func(args)


@pytest.mark.parametrize("env_id", [BOX, "logpush_env/PushT-v0"])
def test_adapter_matches_single_env_step_for_step(env_id):
    """Copy i of the adapter seeded S is the single env reset with S + i, across autoresets."""
    n, seed, limit = 2, 11, 6
    vec = LogPushSB3VecEnv(env_id, n, seed=seed, max_episode_steps=limit)
    singles = [gym.make(env_id, max_episode_steps=limit) for _ in range(n)]
    obs = vec.reset()
    np.testing.assert_array_equal(obs, [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)])
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(2 * limit + 1):
        actions = rng.uniform(-1.2, 1.2, (n, 2))
        obs, rewards, dones, infos = vec.step(actions)
        for i, env in enumerate(singles):
            o, r, terminated, truncated, info = env.step(actions[i])
            assert dones[i] == (terminated or truncated)
            assert rewards[i] == pytest.approx(r, rel=1e-6, abs=1e-6)
            if dones[i]:
                ends += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == (truncated and not terminated)
                assert infos[i]["coverage"] == pytest.approx(info["coverage"])
                o, _ = env.reset()
            else:
                assert infos[i] == {}
            np.testing.assert_array_equal(obs[i], o)
    assert ends == 2 * n


def test_adapter_rho_is_shared_and_checked():
    vec = LogPushSB3VecEnv(BOX, 4, rho=1e-3)
    assert vec.get_attr("rho") == [1e-3] * 4
    vec.env_method("set_rho", 2e-4)
    assert vec.get_attr("rho", indices=[2]) == [2e-4]
    with pytest.raises(ValueError, match="shared"):
        vec.env_method("set_rho", 1e-3, indices=[0])
    with pytest.raises(ValueError, match="-1"):
        vec.set_rho(-1)
    with pytest.raises(ValueError, match="'render'"):
        vec.env_method("render")


def test_curriculum_schedule():
    cur = RhoCurriculum(1e-2, 1e-4, fraction=0.5)
    assert cur(0.0) == pytest.approx(1e-2)
    assert cur(0.25) == pytest.approx(1e-3)
    assert cur(0.5) == pytest.approx(1e-4) and cur(0.9) == pytest.approx(1e-4)
    with pytest.raises(ValueError, match="1e-05"):
        RhoCurriculum(1e-5, 1e-4)
    with pytest.raises(ValueError, match="1.5"):
        RhoCurriculum(1e-2, 1e-4, fraction=1.5)


def test_train_with_curriculum_saves_loads_and_evaluates(tmp_path):
    """A short PPO run through the CLI: the curriculum lowers the training env's rho,
    the saved model loads and evaluates on a suite."""
    out = tmp_path / "run"
    summary = run_cli("train", "--algo", "ppo", "--env", BOX, "--timesteps", 1024, "--n-envs", 4,
                      "--out", out, "--rho", 1e-4, "--rho-start", 1e-2, "--curriculum-fraction", 0.5,
                      "--eval-freq", 256, "--eval-tasks", 4, "--checkpoint-freq", 512, "--no-progress",
                      *[x for hp in TINY_PPO for x in ("--hp", hp)])
    assert summary["env_steps"] == 1024 and summary["rho"] == 1e-4
    for name in ("model.zip", "vecnormalize.pkl", "run.json", "evaluations.csv", "progress.csv", "best/model.zip"):
        assert (out / name).is_file(), name
    assert (out / "checkpoint.pkl").is_file() and len(list(out.glob("resume_*/model.zip"))) == 1
    run = json.loads((out / "run.json").read_text())
    assert run["curriculum"] == {"start": 1e-2, "end": 1e-4, "fraction": 0.5}
    assert run["hyperparams"]["n_steps"] == 32 and run["versions"]["stable_baselines3"]
    assert run["hyperparams"]["reward_type"] == "progress"
    rhos = [float(r["train_rho"]) for r in csv.DictReader((out / "evaluations.csv").open())]
    assert rhos[0] < 1e-2 and rhos[0] > rhos[1] and rhos[-1] == pytest.approx(1e-4)

    agent = SB3Agent.load(out)
    obs = LogPushSB3VecEnv(BOX, 2, seed=0).reset()
    assert agent.act(obs).shape == (2, 2) and agent.act(obs[0]).shape == (2,)
    result = run_cli("evaluate", "--model", out, "--n-tasks", 3, "--out", tmp_path / "eval", "--no-progress")
    assert result["suite"] == "box/test" and result["n_tasks"] == 3 and 0 <= result["success_rate"] <= 1
    assert result["csv"] == str(tmp_path / "eval" / "eval_box_test.csv")
    rows = list(csv.DictReader(open(result["csv"])))
    assert [int(r["seed"]) for r in rows] == list(get_suite("box/test").seeds[:3])


def test_batched_and_single_task_evaluation_agree():
    """Task k of a suite is the same env whether the agent gets all tasks at once or one by one."""

    class Constant:
        batched = True

        def reset(self):
            pass

        def act(self, obs):
            return np.tile([0.7, -0.4], obs.shape[:-1] + (1,))

    class OneAtATime(Constant):
        batched = False

    suite = get_suite("box/validation", n_tasks=3)
    batched, single = run_suite(Constant(), suite), run_suite(OneAtATime(), suite)
    assert [r["seed"] for r in batched] == [r["seed"] for r in single]
    for a, b in zip(batched, single):  # the same episodes, to rounding (a batch of 3 and of 1 fuse differently)
        assert a.keys() == b.keys()
        for key in a:
            assert a[key] == (b[key] if b[key] is None else pytest.approx(b[key], rel=1e-12, abs=1e-12)), key


def test_suites():
    suite = standard_suite("logpush_env/PushT-v0")
    assert suite.name == "pusht/test" and suite.env_id == "logpush_env/PushT-v0"
    assert suite.seeds == tuple(range(suite.seeds[0], suite.seeds[0] + 100))
    assert get_suite("logpush_env/PushBox-v0/validation", 5).seeds == get_suite("box/validation").seeds[:5]
    with pytest.raises(ValueError, match="box/train"):
        get_suite("box/train")
    with pytest.raises(ValueError, match="0"):
        get_suite("box/test", n_tasks=0)


@pytest.mark.parametrize(
    "kwargs, bad",
    [
        (dict(algo="dqn"), "'dqn'"),
        (dict(timesteps=0), "timesteps must be a positive integer, got 0"),
        (dict(timesteps=-5), "-5"),
        (dict(env_id="PushT-v9"), "'PushT-v9'"),
        (dict(n_envs=0), "n_envs must be a positive integer, got 0"),
        (dict(overrides={"learning_rat": 1e-3}), "'learning_rat'"),
        (dict(rho=0.0), "rho must be a finite number > 0, got 0.0"),
        (dict(rho_start=1e-5), "1e-05"),
        (dict(overrides={"reward_type": "sparse"}), "reward_type 'sparse'"),
    ],
)
def test_bad_training_arguments_name_the_value(tmp_path, kwargs, bad):
    args = {**dict(algo="ppo", env_id=BOX, timesteps=1000, out=tmp_path / "bad", progress=False), **kwargs}
    with pytest.raises(ValueError, match=bad.replace("(", r"\(").replace(".", r"\.")):
        train(**args)
    assert not (tmp_path / "bad" / "model.zip").exists()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_training_env_gets_the_presets_reward(algo):
    """The presets train on the progress reward: standing still earns (almost) nothing,
    where the env's default dense reward would be about -2 per step."""
    hp = hyperparams(algo, BOX)
    env = make_training_env(BOX, 4, None, 0, None, hp["reward_type"])
    env.reset()
    _, rewards, _, _ = env.step(np.zeros((4, 2)))
    assert hp["reward_type"] == "progress" and np.all(np.abs(rewards) < 0.05)


def test_hyperparameter_overrides():
    assert parse_overrides(["learning_rate=1e-3", "policy_kwargs={'net_arch': [32]}"]) == {
        "learning_rate": 1e-3, "policy_kwargs": {"net_arch": [32]}}
    assert hyperparams("sac", BOX, {"gamma": 0.9})["gamma"] == 0.9
    with pytest.raises(ValueError, match="'gamma0.9'"):
        parse_overrides(["gamma0.9"])


def test_evaluate_rejects_a_directory_without_a_run(tmp_path):
    with pytest.raises(ValueError, match="run.json"):
        SB3Agent.load(tmp_path)


@pytest.mark.parametrize("obs_type, policy", [("pixels", "ActorCriticCnnPolicy"),
                                              ("environment_state_agent_pos", "MultiInputActorCriticPolicy")])
def test_train_on_other_observations_and_load_them_back(tmp_path, obs_type, policy):
    """The policy follows the observation type, and the loaded agent acts on that observation."""
    out = tmp_path / obs_type
    run = train("ppo", BOX, 64, out, n_envs=2, eval_freq=64, n_eval_tasks=2, progress=False, obs_type=obs_type,
                overrides=dict(n_steps=32, batch_size=32, n_epochs=1))
    assert run["obs_type"] == obs_type and run["hyperparams"]["normalize"]["norm_obs"] == (obs_type != "pixels")
    agent = SB3Agent.load(out)
    assert agent.obs_type == obs_type and type(agent.model.policy).__name__ == policy
    if obs_type == "pixels":  # the preset's small encoder, not SB3's NatureCNN
        assert type(agent.model.policy.features_extractor).__name__ == "PixelFeatures"
    obs = LogPushSB3VecEnv(BOX, 2, seed=0, obs_type=obs_type).reset()
    assert agent.act(obs).shape == (2, 2)
    with pytest.raises(ValueError, match="'rgb'"):
        train("ppo", BOX, 64, tmp_path / "bad", obs_type="rgb", progress=False)


@pytest.mark.parametrize("algo", ["tqc", "crossq"])
def test_contrib_agents_train_save_load_and_act(tmp_path, algo):
    """sb3-contrib's off-policy agents go through the same train, run.json and loader as SAC."""
    pytest.importorskip("sb3_contrib", reason="the contrib extra (sb3-contrib) is not installed")
    out = tmp_path / algo
    run = train(algo, BOX, 128, out, n_envs=2, eval_freq=128, n_eval_tasks=2, progress=False,
                overrides=dict(learning_starts=32, batch_size=16, gradient_steps=1, buffer_size=256, device="cpu"))
    assert run["algo"] == algo and run["env_steps"] == 128 and json.loads((out / "run.json").read_text())["algo"] == algo
    agent = load_agent(out)
    assert type(agent.model).__name__ == {"tqc": "TQC", "crossq": "CrossQ"}[algo]
    obs = LogPushSB3VecEnv(BOX, 3, seed=0).reset()
    actions = agent.act(obs)
    assert actions.shape == (3, 2) and np.all(np.abs(actions) <= 1) and np.array_equal(actions, agent.act(obs))


def test_contrib_agents_name_what_they_lack(monkeypatch):
    assert set(SB3_ALGOS) == set(ALGORITHMS)
    with pytest.raises(ValueError, match="crossq has no policy for obs_type 'pixels'"):
        hyperparams("crossq", BOX, obs_type="pixels")
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # as if it were not installed
    with pytest.raises(ValueError, match=r"'tqc' needs sb3-contrib.*\.\[contrib\]"):
        algorithm_class("tqc")
