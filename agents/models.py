"""Stored models, one registry: ``load_agent(model_dir)`` reads the run's ``run.json`` and
gives the agent of its ``algo`` (an object with ``reset()``, ``act(obs)`` on LogPush
observations of its ``obs_type``, ``env_id`` and ``rho``), and ``evaluate_model`` runs it (or
every seed of a sweep) on a seeded suite or in a world (``gym-pusht``).  A stored model
whose files do not read whole is named in one ValueError (``evaluation.stored_files``); one
whose learner needs an extra that is not installed is named by ``missing_extra``.
``stored_models()`` finds the ``models/`` folder.  This module sits above the learners so
that evaluation imports none of them."""
from __future__ import annotations

import importlib.util
from pathlib import Path

from .evaluation import evaluate
from .evaluation.runs import RUN_FILE, chosen_dir, seed_dirs
from .evaluation.stored_files import damage, read_json

SB3_ALGOS = ("ppo", "sac", "tqc", "crossq")  # agents.rl.hyperparams.ALGORITHMS (not imported here: it imports SB3)
FIRST_ORDER_ALGOS = ("shac", "apg")
COMPILED_ALGOS = ("rejax_ppo", "rejax_sac")  # PPO and SAC compiled with the env (agents.compiled_rl)
ACTING_ALGOS = ("diffusion", "diffusion_pusht")  # learners whose acting settings load_agent can replace
READER_ALGOS = ("pose_reader", "keypoint_reader")  # a reader of the state off frames, ahead of a stored state policy
EXTRAS = {"learn": ("equinox", "optax"), "diffusion": ("diffusers",), "rl": ("rejax", "gymnax"),
          "contrib": ("sb3_contrib",)}  # pyproject.toml's extras that a stored model's loading imports
ALGO_EXTRAS = {"shac": "learn", "apg": "learn", "diffusion": "diffusion", "diffusion_pusht": "diffusion",
               "rejax_ppo": "rl", "rejax_sac": "rl", "tqc": "contrib", "crossq": "contrib"}  # the rest: the base install
MODELS_DIR = "models"
CHECKOUT = Path(__file__).resolve().parents[1]  # the repository, for an editable install


def run_algo(model_dir) -> str:
    """The ``algo`` recorded in ``model_dir/run.json`` (a sweep: its first seed's), prefixed
    ``rejax_`` for a learner compiled with the env (run.json's ``backend``); a ValueError names
    a directory that is not a training output, or a run.json that is not JSON."""
    model_dir = Path(model_dir)
    run_path = (seed_dirs(model_dir) or [model_dir])[0] / RUN_FILE
    if not run_path.is_file():
        raise ValueError(f"no {RUN_FILE} in model directory {str(model_dir)!r}: not a `logpush train` output")
    run = read_json(run_path)
    if "algo" not in run:
        raise ValueError(f"{run_path} names no algo: not a `logpush train` output")
    return f"{run['backend']}_{run['algo']}" if run.get("backend") == "rejax" else run["algo"]


def load_agent(model_dir, iterate: str = "chosen", acting: dict | None = None):
    """The agent stored in ``model_dir`` by the learner named in its run.json: its ``best/``
    actor (chosen on the validation suite) where the run keeps one, unless ``iterate`` is
    ``last``.  ``acting`` (a diffusion policy's ``execute``, ``inference_steps``) replaces
    trained settings for acting.  The agent's ``iterate`` says which it is (``best`` or
    ``last``), its ``acting`` what was replaced.  A ValueError names an unknown algo, acting
    settings its learner takes none of, a missing extra, or the stored file that does not
    read whole."""
    algo, acting = run_algo(model_dir), dict(acting or {})
    if algo not in LOADERS:
        raise ValueError(f"model directory {str(model_dir)!r} holds a run of unknown algo {algo!r}; "
                         f"known: {sorted(LOADERS)}")
    if acting and algo not in ACTING_ALGOS:
        raise ValueError(f"acting settings {sorted(acting)} apply to {' and '.join(ACTING_ALGOS)} models; "
                         f"{str(model_dir)!r} holds {algo}")
    needs = missing_extra(model_dir)
    if needs:
        raise ValueError(f"model directory {str(model_dir)!r}: {needs}")
    path = chosen_dir(model_dir, iterate)
    try:
        agent = LOADERS[algo](path, **acting)
    except Exception as error:  # a damaged file reads as whatever its reader raises: name it instead
        problem = damage(path)
        if problem:
            raise ValueError(problem) from error
        raise
    agent.iterate, agent.acting = ("best" if path != Path(model_dir) else "last"), acting
    return agent


def _sb3(path):
    from .rl.policy import SB3Agent

    return SB3Agent.load(path)


def _compiled(path):
    from .compiled_rl.agent import CompiledAgent

    return CompiledAgent.load(path)


def _bc(path):  # behaviour cloning and DAgger (of the planner)
    from .imitation.bc import BCAgent

    return BCAgent.load(path)


def _first_order(path):
    from .first_order.agent import FirstOrderAgent

    return FirstOrderAgent.load(path)


def _student(path):  # a student of a stored teacher
    from .imitation.student_policy import StudentAgent

    return StudentAgent.load(path)


def _pose_reader(path):  # the block's pose read off frames by its colour, ahead of a stored state policy
    from .perception.pose_reader import POLICY_DIR, ReaderAgent

    return ReaderAgent(load_agent(Path(path) / POLICY_DIR))


def _keypoint_reader(path):  # learned keypoints of the block, ahead of a stored state policy
    from .perception.keypoint_reader import KeypointReader
    from .perception.pose_reader import POLICY_DIR, ReaderAgent

    return ReaderAgent(load_agent(Path(path) / POLICY_DIR), KeypointReader.load(path).read_state)


def _diffusion(path, **acting):
    from .imitation.diffusion import DiffusionAgent

    return DiffusionAgent.load(path, **acting)


def _pusht_diffusion(path, **acting):  # Diffusion Policy on its own push-T layout (gym-pusht's units)
    from .imitation.pusht_policy import PushTDiffusionAgent

    return PushTDiffusionAgent.load(path, **acting)


LOADERS = {**dict.fromkeys(SB3_ALGOS, _sb3), **dict.fromkeys(COMPILED_ALGOS, _compiled), "bc": _bc,
           **dict.fromkeys(FIRST_ORDER_ALGOS, _first_order), "dagger": _student, "pose_reader": _pose_reader,
           "keypoint_reader": _keypoint_reader, "diffusion": _diffusion, "diffusion_pusht": _pusht_diffusion}


def missing_extra(model_dir) -> str | None:
    """What loading the model in ``model_dir`` needs that is not installed, in one line (the
    extra and how to install it), or None; a reader: its state policy's needs."""
    algo = run_algo(model_dir)
    if algo in READER_ALGOS:
        from .perception.pose_reader import POLICY_DIR

        return missing_extra(Path(model_dir) / POLICY_DIR)
    extra = ALGO_EXTRAS.get(algo)
    absent = [m for m in EXTRAS.get(extra, ()) if not installed(m)]
    return (f"its learner ({algo}) needs the `{extra}` extra ({', '.join(absent)} not installed): "
            f"pip install -e '.[{extra}]'") if absent else None


def installed(module: str) -> bool:
    """Whether ``module`` can be imported (found, not imported)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def stored_models(folder=None) -> Path:
    """The folder of stored models: ``folder`` if given, else ``./models`` where it exists,
    else the checkout's ``models/`` (an editable install run from another folder); a
    ValueError says where it looked and how to point it there."""
    if folder is not None:
        if not Path(folder).is_dir():
            raise ValueError(f"--models {str(folder)!r} is not a folder")
        return Path(folder)
    for candidate in (Path(MODELS_DIR), CHECKOUT / MODELS_DIR):
        if candidate.is_dir():
            return candidate
    raise ValueError(f"no stored models in ./{MODELS_DIR} or {CHECKOUT / MODELS_DIR}: pass --models DIR "
                     "(a clone's models/ folder)")


def agent_loader(iterate: str = "chosen", acting: dict | None = None):
    """``load_agent`` with ``iterate`` and ``acting`` fixed (a picklable callable for executors)."""
    from functools import partial

    return load_agent if iterate == "chosen" and not acting else partial(load_agent, iterate=iterate, acting=acting)


def evaluate_model(model_dir, iterate: str = "chosen", world: str | None = None, acting: dict | None = None,
                   **kwargs) -> dict:
    """The agent of ``model_dir``'s learner (``iterate``, ``acting``: as ``load_agent``), or every seed of
    a sweep: on a seeded LogPush suite (``agents.evaluation.evaluate.evaluate_model``;
    keywords: suite, n_tasks, rho, out, progress, executor, workers, address, substeps), or in
    ``world`` (``agents.evaluation.episodes.evaluate_in_world``; keywords: episodes,
    first_seed, max_steps, out, progress, executor, workers, address)."""
    if world is None:
        return evaluate.evaluate_model(model_dir, agent_loader(iterate, acting), **kwargs)
    from .evaluation.episodes import evaluate_in_world

    return evaluate_in_world(model_dir, agent_loader(iterate, acting), world, **kwargs)
