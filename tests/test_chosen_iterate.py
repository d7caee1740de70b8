"""The chosen iterate: a stored run acts with the ``best/`` actor that its training chose on
the validation suite (evaluate, compare, the teachers), and ``--last-iterate`` gives the last."""
import json

import numpy as np
import pytest

from agents.evaluation.evaluate import run_suite, summarize
from agents.evaluation.runs import BEST_DIR, CHOICE_FILE, choose, chosen_dir, write_choice
from agents.evaluation.suites import get_suite
from agents.first_order.agent import FirstOrderAgent
from agents.models import load_agent

RUN = "models/pusht_gym_shac/seed_0"


def history(*scores):
    return [{"timesteps": 100 * (i + 1), "success_rate": s, "final_coverage_mean": c} for i, (s, c) in enumerate(scores)]


def test_choice_is_the_first_best_validation_score():
    assert choose(history((0.2, 0.5), (0.9, 0.8), (0.9, 0.9), (0.5, 0.99))) == 2  # success first, then coverage
    assert choose(history((0.0, 0.1), (1.0, 0.9), (1.0, 0.9), (0.7, 0.8))) == 1  # a tie keeps the earlier one
    with pytest.raises(ValueError, match="no evaluations"):
        choose([])


def test_choice_reads_only_a_validation_suite(tmp_path):
    with pytest.raises(ValueError, match="pusht/test"):
        write_choice(tmp_path, history((1.0, 0.9)), "pusht/test")
    choice = write_choice(tmp_path, history((0.1, 0.2), (0.6, 0.7), (0.3, 0.9)), "pusht/validation")
    stored = json.loads((tmp_path / BEST_DIR / CHOICE_FILE).read_text())
    assert stored == choice and stored["index"] == 1 and stored["chosen"]["timesteps"] == 200
    assert [p["success_rate"] for p in stored["curve"]] == [0.1, 0.6, 0.3]


def test_load_agent_takes_the_chosen_iterate_unless_told():
    chosen, last = load_agent(RUN), load_agent(RUN, "last")
    assert (chosen.iterate, last.iterate) == ("best", "last")
    assert chosen_dir(RUN).name == BEST_DIR and chosen_dir(RUN, "last").name == "seed_0"
    obs = np.random.default_rng(0).uniform(-0.2, 0.2, (8, 6)).astype(np.float32)
    np.testing.assert_array_equal(chosen.act(obs), FirstOrderAgent.load(f"{RUN}/best").act(obs))
    assert not np.allclose(chosen.act(obs), last.act(obs))
    with pytest.raises(ValueError, match="'newest'"):
        load_agent(RUN, "newest")


def test_stored_choice_is_the_best_actors_validation_score():
    """The stored best/ actor, run again on the validation suite it was chosen on, scores
    what its choice.json records (so the choice read that suite and no other)."""
    choice = json.loads((chosen_dir(RUN) / CHOICE_FILE).read_text())
    agent = load_agent(RUN)
    suite = get_suite(choice["suite"], 64)
    assert suite.name.endswith("/validation")
    result = summarize(run_suite(agent, suite, rho=agent.rho))
    assert result["success_rate"] == choice["chosen"]["success_rate"]
    assert result["final_coverage_mean"] == pytest.approx(choice["chosen"]["final_coverage_mean"], abs=1e-9)
    assert choice["chosen"] == choice["curve"][choose(choice["curve"])]


def test_a_stricter_validation_threshold_ends_episodes_later():
    """Validation at coverage 0.97 (SHAC's ``validation_threshold``): an episode succeeds only
    at that coverage, never sooner than at the default 0.95, and ends there."""
    agent = load_agent(RUN)
    suite = get_suite("pusht_gym/validation", 16)
    default, strict = (run_suite(agent, suite, rho=agent.rho, success_threshold=t) for t in (None, 0.97))
    assert sum(r["success"] for r in default) >= 8  # the chosen actor succeeds on most
    for loose, tight in zip(default, strict):
        if tight["success"]:
            assert tight["final_coverage"] >= 0.97 and loose["success"]
            assert tight["steps_to_success"] >= loose["steps_to_success"]
        if loose["success"]:
            assert loose["final_coverage"] >= 0.95
    assert [r["steps"] for r in strict] != [r["steps"] for r in default]  # the threshold mattered


def test_a_randomised_validation_draws_the_same_models_every_time():
    """Validation on randomised models (SHAC's ``validation_randomise``): two calls see the
    same draws, and the draws change the episodes against the nominal model's."""
    agent = load_agent(RUN)
    suite = get_suite("pusht_gym/validation", 16)
    ranges = {"k_a": (1500.0, 2271.0), "com_y": (-0.0067, -0.0044)}
    first, again = (run_suite(agent, suite, rho=agent.rho, randomise=ranges) for _ in range(2))
    nominal = run_suite(agent, suite, rho=agent.rho)
    assert first == again
    assert [r["final_coverage"] for r in first] != [r["final_coverage"] for r in nominal]


def test_evaluate_says_which_iterate(capsys, tmp_path):
    from logpush_env.cli import main

    for flags, iterate in (([], "best"), (["--last-iterate"], "last")):
        main(["evaluate", "--model", RUN, "--n-tasks", "2", "--no-progress", "--out", str(tmp_path), *flags])
        assert json.loads(capsys.readouterr().out)["iterate"] == iterate
