"""Jitted kernels on flat float64 arrays, for fast host calls.

Passing a pytree of parameters and getting a dict of outputs costs more host
time than the physics of one step, so these kernels take and return flat
arrays: the numeric parameters (``PARAM_FIELDS``), the env state
(q, sigma, goal) and one output row per copy, plus the observation of the
chosen type when it is not the state vector (a 96x96 frame from ``raster`` or
``gym_raster``, or the block outline), computed in the same call.  ``Kernel`` is built once per
(static model, config, observation type) and shared by every env that uses
them; the batched variants ``vmap`` the same functions over copies.
"""
from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import functional as F
from .coverage import outline, to_world
from .params import ModelParams
from .gym_raster import gym_scene_frame
from .raster import PIXELS, canvas, scene_frame

OBS_TYPES = ("state", "environment_state_agent_pos", "pixels", "gym_pixels")
FRAME_TYPES = ("pixels", "gym_pixels")  # 96 x 96 RGB frames: LogPush's style, gym-pusht's (``gym_raster``)
PARAM_FIELDS = ("h", "k_a", "mass", "inertia", "mu", "rho", "pusher_radius", "u_max", "com_x", "com_y")


class Layout(NamedTuple):
    """Slices of the flat state and output rows."""

    nq: int
    n_rows: int
    n_pairs: int
    n_obs: int

    @property
    def n_state(self) -> int:
        return self.nq + self.n_rows + 3

    def unpack_state(self, flat):
        q = flat[..., : self.nq]
        sigma = flat[..., self.nq : self.nq + self.n_rows]
        return q, sigma, flat[..., self.nq + self.n_rows :]

    # output row: state | obs | reward, terminated | coverage, pos_error, angle_error,
    #             is_success | forces (2 per pair) | iterations, residual, converged
    @property
    def out_slices(self):
        return _out_slices(self)


@lru_cache(maxsize=None)
def _out_slices(layout: Layout) -> dict:
    """Name -> slice of an output row (computed once per layout)."""
    names = ["state", "obs", "reward", "terminated", "coverage", "pos_error", "angle_error", "is_success"]
    sizes = [layout.n_state, layout.n_obs, 1, 1, 1, 1, 1, 1]
    names += ["contact_forces", "solver_iterations", "solver_residual", "solver_converged"]
    sizes += [2 * layout.n_pairs, 1, 1, 1]
    out, start = {}, 0
    for name, size in zip(names, sizes):
        out[name] = slice(start, start + size)
        start += size
    return out


def param_vector(params: ModelParams) -> np.ndarray:
    """The numeric parameters as a float64 vector (order ``PARAM_FIELDS``)."""
    return np.array([float(getattr(params, f)) for f in PARAM_FIELDS])


class Kernel:
    """Jitted single and batched reset/step for one static model, config and observation
    type.  Every call returns, beside the state and output rows, ``extra``: the
    observation when it is not the state vector (``pixels``: frames (..., 96, 96, 3)
    uint8; ``environment_state_agent_pos``: the block outline's vertices in the world,
    (..., 2 n_vertices), m), else None."""

    def __init__(self, template: ModelParams, config: F.Config, obs_type: str = "state"):
        if obs_type not in OBS_TYPES:
            raise ValueError(f"unknown obs_type {obs_type!r}; choose one of {OBS_TYPES}")
        self.template = template
        self.config = config
        self.obs_type = obs_type
        self.canvas = canvas(template, PIXELS) if obs_type == "pixels" else None
        n_obs = int(F.observe(template, config, F.reset_state(template, jnp.zeros(template.nq), jnp.zeros(3))).shape[0])
        self.layout = Layout(template.nq, template.n_rows, template.n_pairs, n_obs)
        self.step = jax.jit(self._step_packed)
        self.reset = jax.jit(self._reset)
        self.restart = jax.jit(self._restart)
        self.step_batch = jax.jit(self._step_batch)
        self.reset_batch = jax.jit(self._reset_batch)

    def params(self, vector) -> ModelParams:
        return self.template.replace(**{f: vector[i] for i, f in enumerate(PARAM_FIELDS)})

    def _pack_state(self, state: F.State):
        return jnp.concatenate([state.q, state.sigma, state.goal])

    def _unpack_state(self, flat) -> F.State:
        q, sigma, goal = self.layout.unpack_state(flat)
        return F.State(q=q, sigma=sigma, goal=goal)

    def _extra(self, params, state: F.State):
        """The observation of this kernel's type when it is not the state vector, else None."""
        if self.obs_type == "pixels":
            return scene_frame(self.canvas, params, state.q, state.goal)
        if self.obs_type == "gym_pixels":
            return gym_scene_frame(params, state.q, state.goal, PIXELS)
        if self.obs_type == "environment_state_agent_pos":
            return to_world(jnp.asarray(outline(params.boxes)), F.block_pose(params, state.q)).ravel()
        return None

    def _restart(self, vector, q, goal):
        """(flat state, obs row, extra) of an episode starting at q with goal."""
        params = self.params(vector)
        state = F.reset_state(params, q, goal)
        return self._pack_state(state), self._task_row(params, state), self._extra(params, state)

    def _reset(self, vector, key):
        """A sampled task: (flat state, reset row = obs | coverage, pos_error, angle_error,
        is_success, extra)."""
        params = self.params(vector)
        q, goal = F.sample_task(params, key, self.config.random_goal)
        state = F.reset_state(params, q, goal)
        return self._pack_state(state), self._task_row(params, state), self._extra(params, state)

    def _step_packed(self, packed):
        """One copy from one input array (params vector | flat state | action): a single
        host-to-device transfer per call, which is most of a small call's overhead."""
        n, m = len(PARAM_FIELDS), self.layout.n_state
        return self._step(packed[:n], packed[n : n + m], packed[n + m :])

    def _step_batch(self, vector, states, actions):
        """Step all copies: (next flat states (N, n_state), output rows (N, ...), extras);
        ``vector``: one parameter vector for all, or one per copy (N, n_params)."""
        rows, extra = jax.vmap(self._step, in_axes=(0 if vector.ndim == 2 else None, 0, 0))(vector, states, actions)
        return rows[:, : self.layout.n_state], rows, extra

    def _reset_batch(self, vector, keys, states, mask):
        """Sample new tasks for the copies where ``mask``; the others keep their state.
        Each copy's key is split as the single env's is: (keys, states, reset rows, extras);
        rows and extras of the unmasked copies are meaningless."""
        split = jax.vmap(jax.random.split)(keys)
        fresh, rows, extra = jax.vmap(self._reset, in_axes=(0 if vector.ndim == 2 else None, 0))(vector, split[:, 1])
        keys = jnp.where(mask[:, None], split[:, 0], keys)
        return keys, jnp.where(mask[:, None], fresh, states), rows, extra

    def _task_row(self, params, state):
        metrics = F.task_metrics(params, self.config, state)
        obs = F.observe(params, self.config, state).astype(jnp.float64)
        return jnp.concatenate([obs, jnp.stack(metrics).astype(jnp.float64)])

    def _step(self, vector, flat_state, action):
        params = self.params(vector)
        nxt, obs, reward, terminated, info = F.env_step(params, self.config, self._unpack_state(flat_state), action)
        parts = [self._pack_state(nxt), obs.astype(jnp.float64), jnp.stack([reward, terminated.astype(jnp.float64)])]
        parts.append(jnp.stack([info["coverage"], info["pos_error"], info["angle_error"]]))
        parts.append(info["is_success"].astype(jnp.float64)[None])
        parts.append(info["contact_forces"].ravel())
        parts.append(
            jnp.stack(
                [
                    info["solver_iterations"].astype(jnp.float64),
                    info["solver_residual"],
                    info["solver_converged"].astype(jnp.float64),
                ]
            )
        )
        return jnp.concatenate(parts), self._extra(params, nxt)


_KERNELS: dict = {}


def kernel(template: ModelParams, config: F.Config, obs_type: str = "state") -> Kernel:
    """The kernel shared by all envs of one static model, config and observation type
    (numeric fields are arguments; a frame's layout also depends on the pusher radius)."""
    frame = canvas(template, PIXELS) if obs_type == "pixels" else None
    key = (jax.tree_util.tree_structure(template), config, obs_type, frame)
    if key not in _KERNELS:
        _KERNELS[key] = Kernel(template, config, obs_type)
    return _KERNELS[key]
