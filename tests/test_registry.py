"""One registry for every stored model (``agents.models``): each learner that ``logpush train``
makes has a loader, a damaged model is named in one line (the file and what is wrong), a
learner whose extra is not installed is named with the extra, the stored models are found
from any folder, and Diffusion Policy on its own push-T layout acts in LogPush's units."""
import importlib.util
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from agents import models as registry
from agents.evaluation.stored_files import damage, read_json

MODELS = Path(__file__).resolve().parents[1] / "models"


def test_every_learner_that_train_makes_has_a_loader():
    from agents.cli import TRAIN_ALGOS

    assert set(TRAIN_ALGOS) - {"diffusion_pusht"} <= set(registry.LOADERS) and "diffusion_pusht" in registry.LOADERS
    assert {f"rejax_{algo}" for algo in ("ppo", "sac")} <= set(registry.LOADERS)


def test_every_stored_model_reads_whole():
    assert [(d.name, damage(d)) for d in sorted(MODELS.iterdir()) if d.is_dir() and damage(d)] == []


def cut(path: Path, keep: float = 0.5) -> None:
    """Truncate the file at ``path`` to ``keep`` of its bytes, as an interrupted copy does."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.mark.parametrize("stored, damaged, said", [
    ("pusht_shac/seed_0", "best/actor.eqx", "is cut short (truncated?)"),  # SHAC: equinox's arrays
    ("student_pusht_state", "model.pt", "not a whole zip archive (truncated?)"),  # a DAgger student: torch's zip
    ("bc_pusht", "run.json", "is not JSON: Expecting property name"),
])
def test_a_damaged_model_is_one_line_naming_its_file(cli_error, tmp_path, stored, damaged, said):
    model = tmp_path / "model"
    shutil.copytree(MODELS / stored, model)
    if damaged.endswith(".json"):
        path = model / damaged
        path.write_text(path.read_text().replace('"algo"', "algo", 1))
    else:
        cut(model / damaged)
    line = cli_error(["evaluate", "--model", str(model), "--n-tasks", "1", "--no-progress", "--out", str(tmp_path)])
    assert f"{model / damaged}" in line and said in line, line


def test_each_kind_of_stored_file_is_read_by_its_structure(tmp_path):
    np.savez(tmp_path / "a.npz", x=np.arange(1000))
    torch.save({"w": torch.arange(1000)}, tmp_path / "b.pt")
    (tmp_path / "c.pkl").write_bytes(pickle.dumps(list(range(1000))))
    with (tmp_path / "d.eqx").open("wb") as f:
        np.save(f, np.arange(10.0))
        np.save(f, np.float64(3.0))
    (tmp_path / "e.json").write_text('{"algo": "ppo"}')
    kinds = ["a.npz", "b.pt", "c.pkl", "d.eqx", "e.json"]
    if importlib.util.find_spec("msgpack"):  # flax's, with the `rl` extra
        import msgpack

        (tmp_path / "f.msgpack").write_bytes(msgpack.packb({"w": list(range(1000))}))
        kinds.append("f.msgpack")
    assert damage(tmp_path) is None and read_json(tmp_path / "e.json") == {"algo": "ppo"}
    for name in kinds:
        shutil.copy(tmp_path / name, tmp_path / f"whole_{name}")
        cut(tmp_path / name, 0.9)
        problem = damage(tmp_path)
        assert problem.startswith(str(tmp_path / name)), problem
        (tmp_path / f"whole_{name}").replace(tmp_path / name)
    with zipfile.ZipFile(tmp_path / "a.npz", "a") as archive:  # a member whose bytes changed after writing
        info = archive.infolist()[0]
    raw = bytearray((tmp_path / "a.npz").read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 200
    raw[start] ^= 0xFF
    (tmp_path / "a.npz").write_bytes(bytes(raw))
    assert "fails its checksum" in damage(tmp_path)


def test_a_learner_whose_extra_is_missing_is_named_with_the_extra(monkeypatch, cli_error, capsys):
    monkeypatch.setattr(registry, "installed", lambda module: module not in ("diffusers", "equinox"))
    assert registry.missing_extra(MODELS / "diffusion_pusht") == (
        "its learner (diffusion) needs the `diffusion` extra (diffusers not installed): pip install -e '.[diffusion]'")
    assert "`learn` extra (equinox not installed)" in registry.missing_extra(MODELS / "pusht_shac")
    assert registry.missing_extra(MODELS / "student_pusht_state") is None  # torch: the base install
    assert "`learn` extra" in cli_error(["evaluate", "--model", str(MODELS / "pusht_shac/seed_0"), "--no-progress"])
    from agents.compare.compare import stored_methods

    capsys.readouterr()
    made = stored_methods("pusht", False, MODELS, ("shac", "diffusion", "dagger student"))
    assert [m.name for m in made] == ["dagger student"]
    assert capsys.readouterr().out.splitlines() == [
        "skipping shac: its learner (shac) needs the `learn` extra (equinox not installed): pip install -e '.[learn]'",
        "skipping diffusion: its learner (diffusion) needs the `diffusion` extra (diffusers not installed): "
        "pip install -e '.[diffusion]'"]


def test_the_stored_models_are_found_from_any_folder(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    assert registry.stored_models() == MODELS
    (tmp_path / "models").mkdir()
    assert registry.stored_models() == Path("models")  # the folder's own first
    with pytest.raises(ValueError, match="--models 'elsewhere' is not a folder"):
        registry.stored_models("elsewhere")
    (tmp_path / "models").rmdir()
    monkeypatch.setattr(registry, "CHECKOUT", tmp_path / "installed")
    with pytest.raises(ValueError, match=r"no stored models in ./models or .*installed/models: pass --models DIR"):
        registry.stored_models()


class Offset:
    """A stand-in for a policy on gym-pusht's state: its target is the agent's position plus ``d`` px."""

    def __init__(self, d):
        self.d = np.asarray(d, float)

    def reset(self):
        pass

    def act(self, states_px):
        return states_px[:, :2] + self.d


def test_diffusion_policy_of_its_push_t_layout_acts_in_logpush_units():
    """Its target, d px from gym-pusht's agent, is the move of d / 600 m the other way (the
    frame map is a point reflection) in units of u_max, clipped to [-1, 1]; the stored
    policies load through the registry and act both in LogPush and (``gym_policy``) in gym-pusht."""
    from agents.imitation.pusht_policy import PushTDiffusionAgent

    agent = PushTDiffusionAgent(Offset([6.0, -3.0]))
    obs = np.array([[0.01, -0.02, 0.03, 0.04, np.cos(0.5), np.sin(0.5)]] * 2)
    np.testing.assert_allclose(agent.act(obs), [[-0.5, 0.25]] * 2)
    agent = PushTDiffusionAgent(Offset([600.0, 0.0]))
    np.testing.assert_allclose(agent.act(obs[0]), [-1.0, 0.0])
    with pytest.raises(ValueError, match=r"shape \(6,\) or \(N, 6\), got shape \(5,\)"):
        agent.act(np.zeros(5))
    for name in ("diffusion_pusht_mpc_206", "diffusion_pusht_mpc_1024"):
        loaded = registry.load_agent(MODELS / name)
        assert (loaded.env_id, loaded.obs_type, loaded.iterate) == ("logpush_env/PushTGym-v0", "state", "last")
        loaded.reset()
        assert loaded.gym_policy.act(np.array([[256.0, 400.0, 300.0, 250.0, 1.0]])).shape == (1, 2)


def test_evaluate_runs_every_learner_by_one_path(tmp_path, capsys):
    """bc (once reached by a path of its own) and the push-T layout's policy (plain gym-pusht,
    three steps) through ``agents.models.evaluate_model``, as ``logpush evaluate`` runs them."""
    import json

    from logpush_env.cli import main

    capsys.readouterr()
    main(["evaluate", "--model", str(MODELS / "bc_pusht"), "--n-tasks", "2", "--no-progress", "--out", str(tmp_path)])
    summary = json.loads(capsys.readouterr().out)
    assert (summary["n_tasks"], summary["iterate"]) == (2, "last") and (tmp_path / "eval_pusht_test.csv").is_file()
    assert len(summary["success_rate_ci95"]) == 2 and 0 <= summary["dp_score"] <= 1
    pytest.importorskip("gym_pusht")
    result = registry.evaluate_model(MODELS / "diffusion_pusht_mpc_206", world="gym-pusht", episodes=2, first_seed=1000,
                                     max_steps=3, out=tmp_path / "gym", progress=False, acting={"execute": 4})
    assert (result["world"], result["episodes"], result["batch"]) == ("gym-pusht (plain)", 2, 50)
    assert read_json(tmp_path / "gym" / "summary.json")["episodes"] == 2
    assert result["acting"] == {"execute": 4}


def test_acting_settings_replace_a_diffusion_policys_own(capsys):
    """``acting`` (``logpush evaluate --act``) changes how often a diffusion policy samples and
    with how many DDIM steps, nothing else; other keys and other learners are refused by name."""
    from logpush_env.cli import main

    trained = registry.load_agent(MODELS / "diffusion_pusht_mpc_206").gym_policy
    policy = registry.load_agent(MODELS / "diffusion_pusht_mpc_206", acting={"execute": 2, "inference_steps": 5}).gym_policy
    assert (trained.s["execute"], len(trained.ddim.timesteps)) == (8, 10)
    assert (policy.s["execute"], len(policy.ddim.timesteps)) == (2, 5)
    assert {k: v for k, v in policy.s.items() if k not in ("execute", "inference_steps")} == \
        {k: v for k, v in trained.s.items() if k not in ("execute", "inference_steps")}
    obs = np.array([[256.0, 400.0, 300.0, 250.0, 1.0]])
    chunks = []
    for _ in range(4):
        policy.act(obs)
        chunks.append(policy._chunk)
    assert chunks[0] is chunks[1] and chunks[1] is not chunks[2] and chunks[2] is chunks[3]  # a new chunk every 2 steps
    with pytest.raises(ValueError, match=r"only execute and inference_steps can be overridden at load, got \['horizon'\]"):
        registry.load_agent(MODELS / "diffusion_pusht_mpc_206", acting={"horizon": 8})
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--model", str(MODELS / "student_pusht_state"), "--act", "execute=4", "--no-progress"])
    assert exit_info.value.code == 2
    assert "acting settings ['execute'] apply to diffusion and diffusion_pusht models" in capsys.readouterr().err
