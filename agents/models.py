"""Stored models by the learner that made them: ``load_agent(model_dir)`` reads the run's
``run.json`` and gives the agent of its ``algo`` (an object with ``reset()``, ``act(obs)``,
``env_id`` and ``rho``), and ``evaluate_model`` runs it (or every seed of a sweep) on a
seeded suite.  This module sits above the learners so that evaluation imports none of them."""
from __future__ import annotations

import json
from pathlib import Path

from .evaluation import evaluate
from .evaluation.runs import RUN_FILE, chosen_dir, seed_dirs

SB3_ALGOS = ("ppo", "sac", "tqc", "crossq")  # agents.rl.hyperparams.ALGORITHMS (not imported here: it imports SB3)
FIRST_ORDER_ALGOS = ("shac", "apg")
COMPILED_ALGOS = ("rejax_ppo", "rejax_sac")  # PPO and SAC compiled with the env (agents.compiled_rl)


def run_algo(model_dir) -> str:
    """The ``algo`` recorded in ``model_dir/run.json`` (a sweep: its first seed's), prefixed
    ``rejax_`` for a learner compiled with the env (run.json's ``backend``); a ValueError names
    a directory that is not a training output."""
    model_dir = Path(model_dir)
    run_path = (seed_dirs(model_dir) or [model_dir])[0] / RUN_FILE
    if not run_path.is_file():
        raise ValueError(f"no {RUN_FILE} in model directory {str(model_dir)!r}: not a `logpush train` output")
    run = json.loads(run_path.read_text())
    return f"{run['backend']}_{run['algo']}" if run.get("backend") == "rejax" else run["algo"]


def load_agent(model_dir, iterate: str = "chosen"):
    """The agent stored in ``model_dir`` by the learner named in its run.json: its ``best/``
    actor (chosen on the validation suite) where the run keeps one, unless ``iterate`` is
    ``last``.  The agent's ``iterate`` says which it is (``best`` or ``last``)."""
    algo = run_algo(model_dir)
    path = chosen_dir(model_dir, iterate)
    agent = _load(algo, path, model_dir)
    agent.iterate = "best" if path != Path(model_dir) else "last"
    return agent


def _load(algo: str, path: Path, model_dir):
    if algo in SB3_ALGOS:
        from .rl.policy import SB3Agent

        return SB3Agent.load(path)
    if algo in COMPILED_ALGOS:
        from .compiled_rl.agent import CompiledAgent

        return CompiledAgent.load(path)
    if algo == "bc":  # behaviour cloning and DAgger
        from .imitation.bc import BCAgent

        return BCAgent.load(path)
    if algo in FIRST_ORDER_ALGOS:
        from .first_order.agent import FirstOrderAgent

        return FirstOrderAgent.load(path)
    if algo == "dagger":  # a student of a stored teacher
        from .imitation.student_policy import StudentAgent

        return StudentAgent.load(path)
    if algo == "pose_reader":  # the block's pose read off frames, ahead of a stored state policy
        from .perception.pose_reader import POLICY_DIR, ReaderAgent

        return ReaderAgent(load_agent(Path(path) / POLICY_DIR))
    if algo == "keypoint_reader":  # learned keypoints of the block, ahead of a stored state policy
        from .perception.keypoint_reader import KeypointReader
        from .perception.pose_reader import POLICY_DIR, ReaderAgent

        return ReaderAgent(load_agent(Path(path) / POLICY_DIR), KeypointReader.load(path).read_state)
    if algo == "diffusion":
        from .imitation.diffusion import DiffusionAgent

        return DiffusionAgent.load(path)
    raise ValueError(f"model directory {str(model_dir)!r} holds a run of unknown algo {algo!r}")


def agent_loader(iterate: str = "chosen"):
    """``load_agent`` with ``iterate`` fixed (a picklable module-level callable for executors)."""
    from functools import partial

    return load_agent if iterate == "chosen" else partial(load_agent, iterate=iterate)


def evaluate_model(model_dir, iterate: str = "chosen", **kwargs) -> dict:
    """``agents.evaluation.evaluate.evaluate_model`` with the agent of ``model_dir``'s learner
    (``iterate``: as ``load_agent``; keywords: suite, n_tasks, rho, out, progress, executor,
    workers, address, substeps)."""
    return evaluate.evaluate_model(model_dir, agent_loader(iterate), **kwargs)
