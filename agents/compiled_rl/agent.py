"""A compiled PPO or SAC (rejax) on a LogPush env: the algorithm built from a run's settings,
its actor as a controller (``reset()``, ``act(obs)``) and its files: ``actor.msgpack`` (the
actor's flax parameters, ``flax.serialization``) and ``normalizer.npz`` (the observation
normaliser's mean and var; mean 0, var 1 without one)."""
from __future__ import annotations

from functools import partial
from pathlib import Path

import flax
import flax.serialization
import jax
import jax.numpy as jnp
import numpy as np
from rejax import PPO, SAC
from rejax.buffers import Minibatch, ReplayBuffer

from logpush_env.gymnax_env import GymnaxPushEnv

from ..evaluation.runs import read_run
from ..evaluation.suites import base_preset
from .hyperparams import rejax_config

ACTOR_FILE = "actor.msgpack"
NORMALIZER_FILE = "normalizer.npz"
CLASSES = {"ppo": PPO, "sac": SAC}


def make_env(env_id: str, hp: dict, rho: float | None = None, n_hard_tasks: int | None = None) -> GymnaxPushEnv:
    """The gymnax env of ``env_id``'s preset with the run's reward and randomisation, at ``rho``
    (N m); the hard env's: its tasks of the run's ``kind``, a bank of ``n_hard_tasks`` (default:
    the run's ``train_tasks``)."""
    hard = {} if "kind" not in hp else dict(hard_kind=hp["kind"], n_hard_tasks=n_hard_tasks or hp["train_tasks"])
    return GymnaxPushEnv(base_preset(env_id), rho=rho, reward_type=hp["reward_type"],
                         success_threshold=hp["success_threshold"], randomise=hp["randomise"], **hard)


def make_algo(algo: str, env: GymnaxPushEnv, hp: dict):
    """rejax's ``algo`` on ``env`` with the hyperparameters ``hp``.  rejax's observation
    normaliser wraps the env to cast observations to Python floats (float64 under the
    package's x64), so the wrapper is dropped: LogPush's observations are float32 already."""
    built = CLASSES[algo].create(env=env, env_params=env.default_params, **rejax_config(algo, hp))
    return built.replace(env=env)


class UniformReplayBuffer(ReplayBuffer):
    """rejax's replay buffer sampling uniformly with replacement (as SB3 does).  rejax's own
    draws without replacement through ``jax.random.choice`` over the whole buffer, a cost
    that grows with its size: on 2 CPU cores its SAC fell from 1,030 env steps/s with a
    20k buffer to 100 with 300k (docs/rl.md)."""

    @partial(jax.jit, static_argnames=("num",))
    def sample(self, num: int, rng) -> Minibatch:
        index = jax.random.randint(rng, (num,), 0, jnp.maximum(self.num_entries, 1))
        return jax.tree.map(lambda arr: arr[index], self.data)


def init_state(algo, seed: int, log_std_init: float | None = None):
    """rejax's training state from ``seed``, its normalisers in float32 (rejax makes their
    counters float64 under x64, which breaks its own loops' carried types), SAC's replay
    buffer a ``UniformReplayBuffer``, and PPO's Gaussian actor starting at ``log_std_init``
    (None: rejax's 0)."""
    ts = algo.init_state(jax.random.PRNGKey(seed))
    f32 = partial(jnp.asarray, dtype=jnp.float32)
    changes = {}
    if hasattr(ts, "replay_buffer"):
        buffer = ts.replay_buffer
        changes["replay_buffer"] = UniformReplayBuffer(size=buffer.size, data=buffer.data, index=buffer.index,
                                                       full=buffer.full)
    if log_std_init is not None:
        params = flax.core.unfreeze(ts.actor_ts.params)
        params["params"]["action_log_std"] = jnp.full_like(params["params"]["action_log_std"], log_std_init)
        changes["actor_ts"] = ts.actor_ts.replace(params=params)
    if hasattr(ts, "obs_rms_state"):
        changes["obs_rms_state"] = ts.obs_rms_state.replace(count=f32(ts.obs_rms_state.count))
    if hasattr(ts, "rew_rms_state"):
        rms = ts.rew_rms_state
        changes["rew_rms_state"] = rms.replace(mean=f32(rms.mean), var=f32(rms.var), count=f32(rms.count),
                                               returns=f32(rms.returns))
    return ts.replace(**changes)


def actor_template(algo):
    """The actor's parameters at initialisation (the structure a saved actor is read into)."""
    obs = jnp.zeros((1, *algo.obs_space.shape), jnp.float32)
    key = jax.random.PRNGKey(0)
    return algo.actor.init(key, obs, key)


def save_model(directory, ts) -> None:
    """Write the actor and the observation normaliser of rejax's state ``ts`` into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / ACTOR_FILE).write_bytes(flax.serialization.to_bytes(ts.actor_ts.params))
    rms = ts.obs_rms_state
    np.savez(directory / NORMALIZER_FILE, mean=np.asarray(rms.mean), var=np.asarray(rms.var))


@partial(jax.jit, static_argnums=(0, 1))
def _deterministic(actor, squashed: bool, params, mean, var, obs):
    """The mean action in [-1, 1]: tanh of the squashed Gaussian's mean (SAC), else the
    Gaussian's mean clipped (PPO)."""
    x = (obs.astype(jnp.float32) - mean) / jnp.sqrt(var + 1e-8)
    loc = actor.apply(params, x, method=lambda module, o: module._action_dist(o).mean())
    return jnp.tanh(loc) if squashed else jnp.clip(loc, -1.0, 1.0)


class CompiledAgent:
    """Deterministic actions of a rejax PPO or SAC actor on raw ``state`` observations
    (n_obs,) or (N, n_obs) -> (2,) or (N, 2)."""

    batched = True
    obs_type = "state"

    def __init__(self, algo: str, actor, params, mean, var, env_id: str | None = None, rho=None,
                 hard_kind: str | None = None):
        self.algo, self.actor, self.params = algo, actor, params
        self.mean, self.var = jnp.asarray(mean, jnp.float32), jnp.asarray(var, jnp.float32)
        self.env_id, self.rho = env_id, rho
        self.hard_kind = hard_kind  # the hard task kind it was trained on (its default suite's), or None

    @classmethod
    def from_state(cls, algo_name: str, algo, ts, env_id: str, rho) -> "CompiledAgent":
        """The agent of a training state (what the run evaluates)."""
        rms = ts.obs_rms_state
        return cls(algo_name, algo.actor, ts.actor_ts.params, rms.mean, rms.var, env_id, rho,
                   getattr(algo.env, "hard_kind", None))

    @classmethod
    def load(cls, model_dir) -> "CompiledAgent":
        """The agent saved by a compiled ``train`` in ``model_dir`` (its files and run.json); a
        ValueError names a missing or damaged file."""
        model_dir = Path(model_dir)
        run = read_run(model_dir)
        hp = run["hyperparams"]
        algo = make_algo(run["algo"], make_env(run["env_id"], hp, n_hard_tasks=1), hp)  # acting needs no bank
        try:
            params = flax.serialization.from_bytes(actor_template(algo), (model_dir / ACTOR_FILE).read_bytes())
            with np.load(model_dir / NORMALIZER_FILE) as stats:
                mean, var = stats["mean"], stats["var"]
        except Exception as error:  # a missing, truncated or foreign file raises any of several types
            raise ValueError(f"cannot load the actor in {str(model_dir)!r}: {type(error).__name__}: {error}") from None
        return cls(run["algo"], algo.actor, params, mean, var, run["env_id"], run["rho"], hp.get("kind"))

    def reset(self) -> None:
        """Start of a task (the actor keeps no state)."""

    def act(self, obs) -> np.ndarray:
        obs = jnp.asarray(obs)
        out = _deterministic(self.actor, self.algo == "sac", self.params, self.mean, self.var, jnp.atleast_2d(obs))
        return np.asarray(out, np.float64).reshape(obs.shape[:-1] + (2,))
