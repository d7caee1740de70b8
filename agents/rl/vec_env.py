"""The batched JAX env as a Stable-Baselines3 ``VecEnv``: one jitted call steps every copy.

SB3's conventions: same-step autoreset (a copy that ends returns the first
observation of its next episode, the last one goes to
``infos[i]["terminal_observation"]``), ``infos[i]["TimeLimit.truncated"]`` for
episodes cut by the time limit, and Monitor-style ``infos[i]["episode"]``
(return ``r``, length ``l``, time ``t`` in s) so that SB3 logs episode returns
and success rates without a ``VecMonitor``.  Only copies that ended get a
non-empty info dict; the full per-copy arrays of the last step (coverage,
errors, contact forces, solver stats, before any reset) are in ``last_step``.

Copy ``i`` after ``seed(S)`` (or ``reset_seed=S``) replays a single
``LogPushEnv`` reset with seed ``S + i``, episode after episode.
"""
from __future__ import annotations

import time

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from logpush_env.env import LogPushEnv
from logpush_env.registration import MAX_EPISODE_STEPS
from logpush_env.vector_env import TASK_KEYS, BatchedEnv, copy_of, select

from ..evaluation.suites import preset_of


class LogPushSB3VecEnv(VecEnv):
    """``num_envs`` copies of a LogPush env id for SB3.

    rho: log-barrier weight, N m (the preset's by default), shared by all copies
    and changed with ``set_rho``.  ``env_kwargs``: ``LogPushEnv``'s obs_type
    (``state``: float32 vectors, ``MlpPolicy``; ``pixels``: 96x96x3 uint8 frames,
    ``CnnPolicy``; ``environment_state_agent_pos``: a dict, ``MultiInputPolicy``),
    reward_type, random_goal, success_threshold.
    """

    def __init__(self, env_id: str, num_envs: int, rho=None, seed: int | None = None,
                 max_episode_steps: int = MAX_EPISODE_STEPS, **env_kwargs):
        single = LogPushEnv(preset_of(env_id), rho=rho, **env_kwargs)  # validates, gives the spaces
        self.env_id = env_id
        self.batch = BatchedEnv(single.params, single.config, num_envs, max_episode_steps, single.obs_type)
        self.render_mode = None
        super().__init__(self.batch.num_envs, single.observation_space, single.action_space)
        self.last_step: dict = {}
        self._actions = None
        self._returns = np.zeros(self.num_envs)
        self._start = time.perf_counter()
        if seed is not None:
            self.seed(seed)

    # --- rho ------------------------------------------------------------------------------
    @property
    def rho(self) -> float:
        """The current log-barrier weight, N m."""
        return float(self.batch.params.rho)

    def set_rho(self, rho) -> None:
        """Set rho (N m) for every copy from the next step on."""
        self.batch.set_rho(rho)

    # --- VecEnv API ---------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        if self._seeds[0] is not None or self.batch.keys is None:
            self.batch.seed(self._seeds[0])
        self._reset_seeds()
        self._reset_options()
        obs, _ = self.batch.reset()
        self._returns[:] = 0.0
        return obs

    def step_async(self, actions) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs, -1)

    def step_wait(self):
        out = self.batch.step(self._actions)
        self.last_step = out
        obs, reward = out["obs"], out["reward"].astype(np.float32)
        dones = out["terminated"] | out["truncated"]
        self._returns += out["reward"]
        infos = [{} for _ in range(self.num_envs)]
        ended = np.flatnonzero(dones)
        if ended.size:
            lengths = self.batch.elapsed[ended].copy()
            reset_obs, _ = self.batch.reset(dones)
            now = round(time.perf_counter() - self._start, 6)
            for j, i in enumerate(ended):
                infos[i] = {
                    "terminal_observation": copy_of(obs, i),
                    "TimeLimit.truncated": bool(out["truncated"][i]),
                    "episode": {"r": float(self._returns[i]), "l": int(lengths[j]), "t": now},
                    **{k: out[k][i].item() for k in TASK_KEYS},
                }
            obs = select(dones, reset_obs, obs)
            self._returns[ended] = 0.0
        return obs, reward, dones, infos

    def close(self) -> None:
        """Nothing to release (the kernels are shared)."""

    def _indices(self, indices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices=None) -> list:
        """An attribute shared by all copies (``rho``, ``render_mode``, ``params``, ``config``, ``max_episode_steps``), per copy."""
        owner = self if attr_name in ("rho", "render_mode") else self.batch
        if not hasattr(owner, attr_name):
            raise AttributeError(f"LogPush copies have no attribute {attr_name!r}")
        return [getattr(owner, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        """Only ``rho`` can be set, for all copies at once."""
        self.env_method("set_rho" if attr_name == "rho" else attr_name, value, indices=indices)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        """Only ``set_rho``, for all copies at once (they share their parameters)."""
        if method_name != "set_rho":
            raise ValueError(f"LogPush copies support only env_method('set_rho', rho), got {method_name!r}")
        if len(self._indices(indices)) != self.num_envs:
            raise ValueError(f"rho is shared by all copies; got indices={indices!r}")
        self.set_rho(*method_args, **method_kwargs)
        return [None] * self.num_envs

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

