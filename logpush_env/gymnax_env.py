"""LogPush as a gymnax ``Environment``: the interface of the JAX RL ecosystem's compiled
trainers (rejax; PureJaxRL-style loops), over the same pure step as every other env
(``functional.env_step``).

``GymnaxPushEnv(preset, ...)`` takes the Gymnasium env's options (rho, substeps,
reward_type, random_goal, success_threshold) and per-copy domain randomisation
(``randomise``: {parameter: (low, high)}, ``logpush_env.randomisation``), each episode drawing
its own parameters at reset.  ``step`` autoresets (gymnax's contract): ``done`` is
terminated (coverage reached) or truncated (``max_steps_in_episode``, 300 as the registered
ids), and ``info`` tells them apart.  The model parameters travel in ``EnvParams.model`` (a
pytree: rho can change between compiled calls without a new compile).  Observations and
rewards are float32 (what the networks take); the physics stays float64.

``hard_kind`` (``hard_tasks.KINDS``): the hard suite's tasks of that kind
(``logpush_env/PushTHard-v0``).  ``hard_tasks.make_task`` draws with numpy, so the env holds a
bank of ``n_hard_tasks`` pre-drawn training tasks (``hard_bank``: the tasks of that kind among
the seeds 0, 1, 2, ..., far below the validation and test splits' seeds) in ``EnvParams``
(``tasks_q0`` (n, nq), ``tasks_goal`` (n, 3)), and each reset takes one of them, uniformly by
index (jittable).  The model is the kind's world (``hard_tasks.kind_params``) and the goal is
observed as the hard env observes it (random goals), so a policy trained here acts in
``gym.make("logpush_env/PushTHard-v0")`` on the tasks of its kind.
"""
from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from gymnax.environments import environment, spaces

from . import functional as F
from .env import check_rho
from .params import PRESETS, ModelParams
from .params import preset as preset_params
from .randomisation import check_ranges
from .registration import MAX_EPISODE_STEPS


@struct.dataclass
class EnvState:
    """physics: the functional state; time: steps in this episode; values: this episode's
    randomised parameters (len(randomise),)."""

    physics: F.State
    time: jax.Array
    values: jax.Array


@struct.dataclass
class EnvParams:
    """model: the (nominal) model parameters; max_steps_in_episode: the truncation length."""

    model: ModelParams
    max_steps_in_episode: int = MAX_EPISODE_STEPS
    tasks_q0: jax.Array | None = None  # hard tasks: the bank's starts (n, nq)
    tasks_goal: jax.Array | None = None  # and goals (n, 3)


HARD_PRESETS = ("pusht", "pusht_gym")  # the presets the hard tasks are drawn on (``LogPushEnv(hard=True)``)


def hard_training_seeds(kind: str, n: int) -> list:
    """The first ``n`` task seeds of ``kind`` (``hard_tasks.kind_of``): 3 i + the kind's index,
    i < n (training seeds: below 3 n, far below the splits' 1,000,000)."""
    from .hard_tasks import KINDS

    if kind not in KINDS:
        raise ValueError(f"unknown hard task kind {kind!r}; choose one of {KINDS}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 100_000:
        raise ValueError(f"n_hard_tasks must be an integer in [1, 100000], got {n!r}")
    return [3 * i + KINDS.index(kind) for i in range(int(n))]


@lru_cache(maxsize=16)
def hard_bank(kind: str, n: int, preset: str = "pusht"):
    """The starts (n, nq) and goals (n, 3) of the hard tasks of ``hard_training_seeds(kind, n)``
    on ``preset`` (``hard_tasks.make_task``), float64 numpy (read-only)."""
    from .hard_tasks import make_task

    tasks = [make_task(seed, preset_params(preset)) for seed in hard_training_seeds(kind, n)]
    q0, goal = np.stack([t.q0 for t in tasks]), np.stack([t.goal for t in tasks])
    q0.flags.writeable = goal.flags.writeable = False
    return q0, goal


def bank_task(key, tasks_q0, tasks_goal):
    """One task of a bank (``hard_bank``'s starts (n, nq) and goals (n, 3)), uniformly by index:
    (start (nq,), goal (3,)); jittable."""
    index = jax.random.randint(key, (), 0, tasks_q0.shape[0])
    return tasks_q0[index], tasks_goal[index]


class GymnaxPushEnv(environment.Environment):
    """Push-T (or any preset) for gymnax-style trainers; the arguments as ``LogPushEnv``'s,
    ``randomise`` as the vector env's, ``max_episode_steps`` the truncation."""

    def __init__(self, preset: str = "pusht", rho: float | None = None, reward_type: str = "progress",
                 random_goal: bool = False, success_threshold: float = 0.95, substeps: int = 1,
                 randomise: dict | None = None, max_episode_steps: int = MAX_EPISODE_STEPS,
                 hard_kind: str | None = None, n_hard_tasks: int = 1024):
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; choose one of {PRESETS}")
        if reward_type not in F.REWARD_TYPES:
            raise ValueError(f"unknown reward_type {reward_type!r}; choose one of {F.REWARD_TYPES}")
        if not 0 < float(success_threshold) <= 1:
            raise ValueError(f"success_threshold must be in (0, 1], got {success_threshold!r}")
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}")
        overrides = {"substeps": substeps, **({"rho": check_rho(rho)} if rho is not None else {})}
        self.model = preset_params(preset, **overrides)
        self.hard_kind = hard_kind
        if hard_kind is not None:
            from .hard_tasks import kind_params

            if preset not in HARD_PRESETS:
                raise ValueError(f"hard tasks need a T preset with rotation {HARD_PRESETS}, got {preset!r}")
            self._bank = hard_bank(hard_kind, n_hard_tasks, preset)  # checks the kind and the number
            self.model = kind_params(hard_kind, self.model)
            random_goal = True  # the hard env observes its goal
        self.config = F.Config(reward_type, bool(random_goal), float(success_threshold))
        ranges = check_ranges(self.model, randomise)
        self.randomised = tuple(ranges)
        self._low = tuple(low for low, _ in ranges.values())
        self._high = tuple(high for _, high in ranges.values())
        self.max_episode_steps = max_episode_steps
        self.n_obs = int(F.observe(self.model, self.config, F.reset_state(self.model, jnp.zeros(self.model.nq),
                                                                          jnp.zeros(3))).shape[0])

    @property
    def default_params(self) -> EnvParams:
        bank = {} if self.hard_kind is None else dict(tasks_q0=jnp.asarray(self._bank[0]),
                                                      tasks_goal=jnp.asarray(self._bank[1]))
        return EnvParams(model=self.model, max_steps_in_episode=self.max_episode_steps, **bank)

    def copy_model(self, model: ModelParams, values) -> ModelParams:
        """``model`` with one episode's randomised ``values`` (len(randomised),)."""
        return model.replace(**{name: values[j] for j, name in enumerate(self.randomised)})

    def draw_values(self, key) -> jax.Array:
        """One episode's randomised parameters, uniform in their ranges (len(randomised),)."""
        low, high = jnp.array(self._low, jnp.float64), jnp.array(self._high, jnp.float64)
        return low + (high - low) * jax.random.uniform(key, low.shape, jnp.float64)

    def start(self, q, goal, values=None) -> EnvState:
        """The state of an episode from a given start ``q`` (nq,) and ``goal`` (3,) (a task of a suite)."""
        values = jnp.zeros(len(self.randomised)) if values is None else jnp.asarray(values, jnp.float64)
        return EnvState(physics=F.reset_state(self.model, q, goal), time=jnp.asarray(0, jnp.int32), values=values)

    def reset_env(self, key, params: EnvParams):
        k_task, k_values = jax.random.split(key)
        if self.hard_kind is None:
            q, goal = F.sample_task(params.model, k_task, self.config.random_goal)
        else:  # one task of the bank
            q, goal = bank_task(k_task, params.tasks_q0, params.tasks_goal)
        state = EnvState(physics=F.reset_state(params.model, q, goal), time=jnp.asarray(0, jnp.int32),
                         values=self.draw_values(k_values))
        return self.get_obs(state, params), state

    def step_env(self, key, state: EnvState, action, params: EnvParams):
        model = self.copy_model(params.model, state.values)
        physics, obs, reward, terminated, info = F.env_step(model, self.config, state.physics, action)
        time = state.time + 1
        truncated = (time >= params.max_steps_in_episode) & ~terminated
        info = {k: info[k] for k in ("coverage", "is_success", "solver_converged")}
        info.update(terminated=terminated, truncated=truncated)
        new = EnvState(physics=physics, time=time, values=state.values)
        return obs, new, reward.astype(jnp.float32), terminated | truncated, info

    def get_obs(self, state: EnvState, params=None, key=None) -> jax.Array:
        return F.observe(self.model, self.config, state.physics)

    def is_terminal(self, state: EnvState, params: EnvParams) -> jax.Array:
        metrics = F.task_metrics(params.model, self.config, state.physics)
        return metrics[3] | (state.time >= params.max_steps_in_episode)

    @property
    def name(self) -> str:
        return f"LogPush-{self.model.name}" + ("" if self.hard_kind is None else f"-hard-{self.hard_kind}")

    @property
    def num_actions(self) -> int:
        return 2

    def action_space(self, params=None) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (2,), jnp.float32)

    def observation_space(self, params=None) -> spaces.Box:
        return spaces.Box(-jnp.inf, jnp.inf, (self.n_obs,), jnp.float32)
