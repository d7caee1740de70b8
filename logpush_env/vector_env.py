"""Native batched vector env: all copies stepped by one jitted, vmapped call.

``gymnasium.make_vec("logpush_env/PushT-v0", num_envs=N)`` builds ``LogPushVectorEnv``
(Gymnasium 1.x's default next-step autoreset), for every observation type (pixel
frames are drawn in the same jitted call as the physics).  Copy ``i`` reset with
``seed`` behaves like a single env reset with ``seed + i``, as in ``SyncVectorEnv``;
a list gives each copy its own seed.  ``BatchedEnv`` is the autoreset-free core,
also used by the SB3 adapter.
"""
from __future__ import annotations

import jax
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import functional as F
from .compiled import FRAME_TYPES, PARAM_FIELDS, kernel, param_vector
from .env import LogPushEnv, check_rho
from .params import preset as preset_params
from .processes import check_not_forked
from .randomisation import check_ranges, draw

TASK_KEYS = ("coverage", "pos_error", "angle_error", "is_success")


def per_copy_seeds(seed, num_envs: int, rng=None) -> list:
    """Seeds of ``num_envs`` copies: ``seed + i`` for an int, a list as given (None entries
    drawn from ``rng``, a numpy Generator), all random for None."""
    def draw():
        return int((rng if rng is not None else np.random.default_rng()).integers(2**31))

    if seed is None:
        seed = draw()
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed!r}")
        return [int(seed) + i for i in range(num_envs)]
    seeds = list(seed) if isinstance(seed, (list, tuple, np.ndarray)) else None
    ok = seeds is not None and len(seeds) == num_envs and all(
        s is None or (isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0) for s in seeds
    )
    if not ok:
        raise ValueError(f"seed must be None, an int >= 0 or a list of {num_envs} per-copy seeds (ints >= 0 or None), got {seed!r}")
    return [draw() if s is None else int(s) for s in seeds]


def select(mask, chosen, other):
    """Per copy, ``chosen`` where ``mask`` (N,) else ``other``: arrays (N, ...) or dicts of them."""
    if isinstance(chosen, dict):
        return {k: select(mask, chosen[k], other[k]) for k in chosen}
    return np.where(np.reshape(mask, (-1,) + (1,) * (np.ndim(chosen) - 1)), chosen, other)


def copy_of(obs, i: int):
    """The observation of copy ``i`` of a batch (an array (N, ...) or a dict of them)."""
    return {k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i]


class BatchedEnv:
    """``num_envs`` copies of one task on flat arrays (numpy in and out, state on the device).

    ``reset(mask)`` samples new tasks for the masked copies; ``step(actions)``
    steps every copy and counts episode steps; neither resets by itself.
    Observations of ``obs_type`` (``compiled.OBS_TYPES``): state rows (N, n_obs)
    float32, frames (N, 96, 96, 3) uint8, or the dict of ``environment_state``
    (N, 2 n_vertices) and ``agent_pos`` (N, 2), float64, m.  ``state_obs`` holds the
    state rows of the last reset or step whatever ``obs_type`` is (what a privileged
    teacher reads beside a pixel student).  ``randomise``: domain randomisation, {parameter:
    (low, high)} (``randomisation``): every reset draws the reset copies' parameters anew
    (generator seeded with ``randomise_seed``); ``copy_vectors`` holds each copy's (N, n_params).
    """

    def __init__(self, params, config: F.Config, num_envs: int, max_episode_steps: int | None = 300,
                 obs_type: str = "state", randomise=None, randomise_seed: int | None = None):
        check_not_forked()
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs!r}")
        self.params, self.config, self.num_envs = params, config, int(num_envs)
        self.obs_type = obs_type
        self.max_episode_steps = max_episode_steps
        self.kernel = kernel(params, config, obs_type)
        self.vector = param_vector(params)
        self.ranges = check_ranges(params, randomise)
        self.randomiser = np.random.default_rng(randomise_seed)
        self.copy_vectors = np.repeat(self.vector[None], self.num_envs, axis=0)
        self.layout = self.kernel.layout
        self.keys = None
        self.states = None
        self.elapsed = np.zeros(self.num_envs, np.int64)
        self.state_obs = None

    def __getstate__(self):
        """Everything but the compiled kernel (rebuilt on load); device arrays as numpy."""
        state = {k: v for k, v in self.__dict__.items() if k != "kernel"}
        state["keys"] = None if self.keys is None else np.asarray(self.keys)
        state["states"] = None if self.states is None else np.asarray(self.states)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.kernel = kernel(self.params, self.config, self.obs_type)
        if self.keys is not None:
            self.keys = jax.numpy.asarray(self.keys)

    def _observations(self, state_obs, extra, states):
        """Observations of ``obs_type`` from the kernel's state rows, extra output and states."""
        self.state_obs = state_obs.astype(np.float32)
        if self.obs_type == "state":
            return self.state_obs  # one conversion serves both
        if self.obs_type in FRAME_TYPES:
            return np.array(extra)  # a writable copy of the device buffer
        q = self.layout.unpack_state(np.asarray(states))[0]
        return {"environment_state": np.array(extra), "agent_pos": q[:, :2].copy()}

    def _vectors(self):
        """The kernel's parameter argument: one vector, or one per copy when randomised."""
        return self.copy_vectors if self.ranges else self.vector

    def set_rho(self, rho) -> None:
        """Set the log-barrier weight (N m) of every copy (a randomised rho keeps its draws)."""
        self.params = self.params.replace(rho=check_rho(rho))
        self.vector = param_vector(self.params)
        if "rho" not in self.ranges:
            self.copy_vectors[:, PARAM_FIELDS.index("rho")] = float(self.params.rho)

    def seed(self, seed=None) -> None:
        """Copy i gets the key of a single env reset with ``seed + i`` (a random seed if None),
        or with ``seed[i]`` for a list of per-copy seeds (None entries: random)."""
        self.keys = jax.vmap(jax.random.PRNGKey)(np.asarray(per_copy_seeds(seed, self.num_envs)))
        self.states = np.zeros((self.num_envs, self.layout.n_state))

    def reset(self, mask=None):
        """Reset the copies in ``mask`` (all by default): (obs (N, n_obs), task metrics (N, 4))
        for every copy (rows of unmasked copies are meaningless)."""
        if self.keys is None:
            self.seed(None)
        mask = np.ones(self.num_envs, bool) if mask is None else np.asarray(mask, bool)
        if self.ranges:
            self.copy_vectors[mask] = draw(self.vector, self.ranges, self.randomiser, int(mask.sum()))
        self.keys, self.states, rows, extra = self.kernel.reset_batch(self._vectors(), self.keys, self.states, mask)
        self.elapsed[mask] = 0
        rows = np.asarray(rows)
        n_obs = self.layout.n_obs
        return self._observations(rows[:, :n_obs], extra, self.states), rows[:, n_obs:]

    def step(self, actions):
        """Step every copy with ``actions`` (N, 2) in [-1, 1] (clipped): a dict of arrays
        (obs, reward, terminated, truncated and the info fields)."""
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got shape {actions.shape}")
        if not np.all(np.isfinite(actions)):
            bad = np.argwhere(~np.isfinite(actions))[0][0]
            raise ValueError(f"actions must be finite, got {actions[bad]!r} for copy {bad}")
        self.states, rows, extra = self.kernel.step_batch(self._vectors(), self.states, actions)
        rows = np.asarray(rows)
        self.elapsed += 1
        out = {name: rows[:, sl] for name, sl in self.layout.out_slices.items() if name != "state"}
        result = {name: value[:, 0] if value.shape[1] == 1 else value for name, value in out.items()}
        result["obs"] = self._observations(out["obs"], extra, self.states)
        result["contact_forces"] = out["contact_forces"].reshape(self.num_envs, -1, 2)
        for flag in ("terminated", "is_success", "solver_converged"):
            result[flag] = result[flag] > 0.5
        result["solver_iterations"] = result["solver_iterations"].astype(np.int64)
        limit = self.max_episode_steps
        result["truncated"] = (self.elapsed >= limit) & ~result["terminated"] if limit else np.zeros(self.num_envs, bool)
        return result


class LogPushVectorEnv(VectorEnv):
    """``num_envs`` LogPush envs in one jitted call, next-step autoreset.

    Same keywords as ``LogPushEnv`` (every observation type).  infos hold, per
    copy, coverage, pos_error, angle_error, is_success, the contact forces and
    the solver's iterations, residual and convergence (masks ``_name`` all True).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int, preset: str = "pusht", max_episode_steps: int = 300, **kwargs):
        if kwargs.get("render_mode") is not None:
            raise ValueError(f"the vector env does not render, got render_mode={kwargs['render_mode']!r}")
        single = LogPushEnv(preset, **kwargs)  # validates the keywords, gives the spaces
        self.batch = BatchedEnv(single.params, single.config, num_envs, max_episode_steps, single.obs_type)
        self.num_envs = self.batch.num_envs
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._autoreset = np.zeros(self.num_envs, bool)

    @property
    def params(self):
        return self.batch.params

    def set_rho(self, rho) -> None:
        self.batch.set_rho(rho)

    def reset(self, *, seed=None, options=None):
        """``seed``: None, an int (copy i gets seed + i) or a list of per-copy seeds (None
        entries allowed), as ``SyncVectorEnv``."""
        options = dict(options or {})
        unknown = set(options) - {"rho"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; the vector env knows only 'rho'")
        if "rho" in options:
            self.set_rho(options["rho"])
        if seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
            seeds = None if seed is None else per_copy_seeds(seed, self.num_envs)
            super().reset(seed=None if seed is None else int(seed))
            if seeds is not None or self.batch.keys is None:
                self.batch.seed(seeds or int(self.np_random.integers(2**31)))
        else:  # per-copy seeds: the vector env's own generator only fills the None entries
            super().reset(seed=None)
            self.batch.seed(per_copy_seeds(seed, self.num_envs, self.np_random))
        obs, task = self.batch.reset()
        self._autoreset[:] = False
        return obs, self._infos({k: task[:, i] for i, k in enumerate(TASK_KEYS)})

    def step(self, actions):
        out = self.batch.step(actions)
        obs = out["obs"]
        reward, terminated, truncated = out["reward"], out["terminated"], out["truncated"]
        info = {k: out[k] for k in TASK_KEYS + ("contact_forces", "solver_iterations", "solver_residual", "solver_converged")}
        if self._autoreset.any():  # copies that ended last step start over; their action is ignored
            mask = self._autoreset
            reset_obs, task = self.batch.reset(mask)
            obs = select(mask, reset_obs, obs)
            reward, terminated, truncated = np.where(mask, 0.0, reward), terminated & ~mask, truncated & ~mask
            for i, k in enumerate(TASK_KEYS):
                info[k] = np.where(mask, task[:, i], info[k]).astype(info[k].dtype)
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, self._infos(info)

    def _infos(self, info):
        info = dict(info, rho=np.full(self.num_envs, float(self.params.rho)))
        info["is_success"] = np.asarray(info["is_success"]) > 0.5
        info.update({f"_{k}": np.ones(self.num_envs, bool) for k in list(info)})
        return info


def make_vector_env(num_envs: int, preset: str = "pusht", **kwargs) -> LogPushVectorEnv:
    """Vector entry point used by ``gymnasium.make_vec``."""
    return LogPushVectorEnv(num_envs, preset, **kwargs)


def make_batched(preset: str = "pusht", num_envs: int = 1, rho=None, max_episode_steps: int = 300,
                 obs_type: str = "state", randomise=None, randomise_seed: int | None = None, substeps: int = 1,
                 **config):
    """A ``BatchedEnv`` for a preset (``randomise``: per-copy parameter ranges, as
    ``BatchedEnv``; ``substeps``: as ``ModelParams``); ``config`` as ``functional.Config``."""
    params = preset_params(preset, substeps=substeps, **({} if rho is None else {"rho": check_rho(rho)}))
    if "success_threshold" in config:
        config["success_threshold"] = F.check_success_threshold(config["success_threshold"])
    return BatchedEnv(params, F.Config(**config), num_envs, max_episode_steps, obs_type, randomise, randomise_seed)


