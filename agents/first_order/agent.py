"""A trained first-order actor as a controller (``reset()``, ``act(obs)``), and its files:
``actor.eqx`` (equinox ``tree_serialise_leaves``) and ``normalizer.npz`` (the observation
normaliser's mean, var, count)."""
from __future__ import annotations

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from logpush_env import functional as F
from logpush_env.params import preset

from ..evaluation.runs import read_run
from ..evaluation.suites import base_preset
from .iteration import n_obs
from .networks import Actor, Normalizer

ACTOR_FILE = "actor.eqx"
NORMALIZER_FILE = "normalizer.npz"


def save_model(directory, actor: Actor, norm: Normalizer) -> None:
    """Write the actor and the normaliser into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    eqx.tree_serialise_leaves(directory / ACTOR_FILE, actor)
    np.savez(directory / NORMALIZER_FILE, **{k: np.asarray(v) for k, v in norm._asdict().items()})


@eqx.filter_jit
def _deterministic(actor: Actor, norm: Normalizer, obs):
    return jnp.tanh(actor.mean(norm(obs.astype(jnp.float64))))


class FirstOrderAgent:
    """Deterministic actions tanh(mean) in (-1, 1) of a SHAC or APG actor on raw ``state``
    observations (n_obs,) or (N, n_obs) -> (2,) or (N, 2); ``hard_kind``: the hard task kind
    it was trained on (its default suite's, ``hard_<kind>/test``), or None."""

    batched = True
    obs_type = "state"

    def __init__(self, actor: Actor, norm: Normalizer, env_id: str | None = None, rho=None,
                 hard_kind: str | None = None):
        self.actor, self.norm, self.env_id, self.rho, self.hard_kind = actor, norm, env_id, rho, hard_kind

    @classmethod
    def load(cls, model_dir) -> "FirstOrderAgent":
        """The agent saved by a first-order ``train`` in ``model_dir`` (its files and run.json)."""
        model_dir = Path(model_dir)
        run = read_run(model_dir)
        hp = run["hyperparams"]
        kind = hp.get("kind")  # the hard env's: the goal is observed
        size = n_obs(preset(base_preset(run["env_id"])), F.Config(random_goal=kind is not None))
        skeleton = Actor(size, tuple(hp["hidden"]), hp["activation"], hp["log_std_init"], jax.random.PRNGKey(0))
        actor = eqx.tree_deserialise_leaves(model_dir / ACTOR_FILE, skeleton)
        with np.load(model_dir / NORMALIZER_FILE) as stats:
            norm = Normalizer(**{k: jnp.asarray(stats[k]) for k in Normalizer._fields})
        return cls(actor, norm, run["env_id"], run["rho"], kind)

    def reset(self) -> None:
        """Start of a task (the actor keeps no state)."""

    def act(self, obs) -> np.ndarray:
        return np.clip(np.asarray(_deterministic(self.actor, self.norm, jnp.asarray(obs))), -1.0, 1.0)
