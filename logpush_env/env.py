"""The push-T Gymnasium environment around the pure JAX step (``functional``)."""
from __future__ import annotations

import math

import gymnasium as gym
import jax
import numpy as np
from gymnasium import spaces

from . import functional as F
from .compiled import FRAME_TYPES, OBS_TYPES, kernel, param_vector
from .coverage import outline
from .params import PRESETS, gym_arena_walls, preset as preset_params
from .processes import check_not_forked
from .raster import PIXELS

RESET_OPTIONS = ("reset_to_state", "goal", "rho")
SPAWN_TRIES = 100  # random starts drawn at most, with walls or obstacles


def check_rho(rho) -> float:
    """``rho`` as a float, or a ValueError naming it when it is not finite and > 0."""
    try:
        value = float(rho)
    except (TypeError, ValueError):
        raise ValueError(f"rho must be a finite number > 0, got {rho!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"rho must be a finite number > 0, got {rho!r}")
    return value


def observation_space(params, config: F.Config, obs_type: str) -> spaces.Space:
    """The observation space of ``obs_type`` for the model ``params`` (m; pixels uint8)."""
    w = params.workspace
    if obs_type in FRAME_TYPES:
        return spaces.Box(0, 255, (PIXELS, PIXELS, 3), np.uint8)
    if obs_type == "environment_state_agent_pos":
        n = 2 * len(outline(params.boxes))
        return spaces.Dict(
            environment_state=spaces.Box(-2 * w, 2 * w, (n,), np.float64),
            agent_pos=spaces.Box(-w, w, (2,), np.float64),
        )
    pose = [2 * w, 2 * w] + ([1.0, 1.0] if params.rotation else [])
    high = np.array([w, w] + pose + (pose if config.random_goal else []), np.float32)
    return spaces.Box(-high, high, dtype=np.float32)


def check_action(action) -> np.ndarray:
    """``action`` as a float64 array (2,), or a ValueError naming a wrong shape or a non-finite value."""
    action = np.asarray(action, dtype=np.float64)
    if action.shape != (2,):
        raise ValueError(f"action must have shape (2,), got shape {action.shape}: {action!r}")
    if not np.all(np.isfinite(action)):
        raise ValueError(f"action must be finite, got {action!r}")
    return action


class LogPushEnv(gym.Env):
    """A disk pusher moves a block (a T, or a box) on a plane, quasi-dynamically,
    with log-barrier-smoothed contact of weight ``rho`` (N m).

    Action: Box(-1, 1, (2,)), scaled by ``params.u_max`` to the commanded pusher
    displacement per step (m); values outside the box are clipped, and the
    commanded pusher position is kept inside the workspace.  ``h = 0.1 s`` (10 Hz).
    Observation types: ``state`` (see ``functional.observe``),
    ``environment_state_agent_pos`` (block outline vertices in the world, in order
    around the outline, and the pusher position) and ``pixels`` (96x96 RGB uint8, drawn by
    ``raster`` in the same jitted call as the physics).
    Reward: ``progress`` (default), ``dense`` or ``coverage`` (gym-pusht's), see ``functional.reward``.
    Terminates when coverage >= ``success_threshold``.  ``smoothing`` (m, default 0:
    exact) rounds the contact geometry, and ``substeps`` (default 1) linearises the contact
    anew within a step, see ``ModelParams``.  ``walls=True`` adds gym-pusht's arena walls
    (``params.gym_arena_walls``) as hard walls for the block (default False: no walls).
    ``hard=True`` (a T preset): every reset is the hard task of its seed (``hard_tasks``:
    its walls and obstacles, start and goal; the goal observed as with ``random_goal``),
    but for a reset without a seed that gives ``reset_to_state`` or ``goal``: that one keeps
    the last task's world.
    With walls or obstacles, random starts are drawn again until clear of them and given
    starts and goals are checked (``hard_tasks.check_configuration``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        preset: str = "pusht",
        rho: float | None = None,
        obs_type: str = "state",
        reward_type: str = "progress",
        random_goal: bool = False,
        success_threshold: float = 0.95,
        render_mode: str | None = None,
        draw_forces: bool = False,
        smoothing: float = 0.0,
        substeps: int = 1,
        walls: bool = False,
        hard: bool = False,
    ):
        check_not_forked()
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; choose one of {PRESETS}")
        if obs_type not in OBS_TYPES:
            raise ValueError(f"unknown obs_type {obs_type!r}; choose one of {OBS_TYPES}")
        if reward_type not in F.REWARD_TYPES:
            raise ValueError(f"unknown reward_type {reward_type!r}; choose one of {F.REWARD_TYPES}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; choose one of {self.metadata['render_modes']}")
        if not isinstance(walls, (bool, np.bool_)):
            raise ValueError(f"walls must be True or False, got {walls!r}")
        if not isinstance(hard, (bool, np.bool_)):
            raise ValueError(f"hard must be True or False, got {hard!r}")
        if hard and (walls or preset not in ("pusht", "pusht_gym")):
            raise ValueError(f"hard=True needs a T preset with rotation ('pusht', 'pusht_gym') and walls=False, "
                             f"got preset {preset!r}, walls={walls!r}")
        overrides = {"substeps": substeps, **({"smoothing": smoothing} if smoothing else {}),
                     **({"walls": gym_arena_walls()} if walls else {})}
        if rho is not None:
            overrides["rho"] = check_rho(rho)
        self.params = preset_params(preset, **overrides)
        self.hard = bool(hard)
        if self.hard:
            from .hard_tasks import kind_params

            self.params = kind_params("obstacle", self.params)  # each reset sets its task's world
        self.config = F.Config(reward_type, bool(random_goal) or self.hard, F.check_success_threshold(success_threshold))
        self._kernel = kernel(self.params, self.config, obs_type)
        self._vector = param_vector(self.params)
        self.obs_type = obs_type
        self.render_mode = render_mode
        self.draw_forces = draw_forces
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = observation_space(self.params, self.config, obs_type)
        self._key = None
        self.task = None  # the hard task of the last reset (``hard_tasks.HardTask``), with hard=True
        self._state = None  # flat (q, sigma, goal), numpy
        self._forces = None
        self._renderers = {}

    # --- spaces and observations -------------------------------------------------
    def _observation(self, state_obs, extra):
        """The observation of ``obs_type`` from the kernel's state observation and extra output."""
        if self.obs_type == "state":
            return np.asarray(state_obs)
        if self.obs_type in FRAME_TYPES:
            return np.array(extra)  # a writable copy of the device buffer
        return {"environment_state": np.array(extra), "agent_pos": self.q[:2]}

    # --- rho -----------------------------------------------------------------------
    def set_rho(self, rho: float) -> None:
        """Set the log-barrier weight (N m) for the following steps."""
        self.params = self.params.replace(rho=check_rho(rho))
        self._vector = param_vector(self.params)

    @property
    def rho(self) -> float:
        return float(self.params.rho)

    # --- Gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: {RESET_OPTIONS}")
        if "rho" in options:
            self.set_rho(options["rho"])
        if seed is not None or self._key is None:
            self._key = jax.random.PRNGKey(int(self.np_random.integers(2**31)) if seed is None else int(seed))
        given = "reset_to_state" in options or "goal" in options
        if self.hard and (seed is not None or not given or self.task is None):
            state, row, extra = self._hard_reset(seed)
        elif self.hard:  # a given state and/or goal in the last task's world
            state, row, extra = self._kernel.restart(self._vector, self.task.q0, self.task.goal)
        else:
            state, row, extra = self._random_reset()
        if given:
            q, _, goal = self._kernel.layout.unpack_state(np.asarray(state))
            q = self._checked_state(options["reset_to_state"]) if "reset_to_state" in options else q
            goal = self._checked_goal(options["goal"]) if "goal" in options else goal
            if self._has_world():
                from .hard_tasks import check_configuration

                check_configuration(self.params, q, goal)
            state, row, extra = self._kernel.restart(self._vector, q, goal)
        self._state, row = np.asarray(state), np.asarray(row)
        self._forces = np.zeros((self.params.n_pairs, 2))
        n_obs = self._kernel.layout.n_obs
        info = self._task_info(row[n_obs:])
        if self.render_mode == "human":
            self.render()
        return self._observation(row[:n_obs].astype(np.float32), extra), info

    def _has_world(self) -> bool:
        return bool(self.params.walls or self.params.disks or self.params.polygons)

    def _random_reset(self):
        """The kernel's random start, drawn again (at most ``SPAWN_TRIES`` times) while it
        overlaps the walls or obstacles."""
        for _ in range(SPAWN_TRIES):
            self._key, sub = jax.random.split(self._key)
            state, row, extra = self._kernel.reset(self._vector, sub)
            if not self._has_world():
                return state, row, extra
            from .hard_tasks import START_CLEARANCE, check_configuration

            q, _, goal = self._kernel.layout.unpack_state(np.asarray(state))
            try:
                check_configuration(self.params, q, goal, START_CLEARANCE)
            except ValueError:
                continue
            return state, row, extra
        raise RuntimeError(f"no start clear of the walls and obstacles in {SPAWN_TRIES} draws")

    def _hard_reset(self, seed):
        """The hard task of ``seed`` (drawn from the env's generator when None): its world
        becomes the model's (a kernel per task kind), its start and goal the state."""
        from .hard_tasks import make_task

        task = make_task(int(self.np_random.integers(2**31)) if seed is None else int(seed), self.params)
        if task.params != self.params:
            self.params = task.params
            self._kernel = kernel(self.params, self.config, self.obs_type)
            self._vector = param_vector(self.params)
        self.task = task
        return self._kernel.restart(self._vector, task.q0, task.goal)

    def step(self, action):
        action = check_action(action)
        row, extra = self._kernel.step(np.concatenate([self._vector, self._state, action]))
        row = np.asarray(row)
        out = self._kernel.layout.out_slices
        self._state = row[out["state"]]
        self._forces = row[out["contact_forces"]].reshape(-1, 2)
        j = out["solver_iterations"].start  # then the solver's residual and convergence
        info = {
            **self._task_info(row[out["coverage"].start : out["is_success"].stop]),
            "contact_forces": self._forces,
            "solver_iterations": int(row[j]),
            "solver_residual": float(row[j + 1]),
            "solver_converged": bool(row[j + 2]),
        }
        if self.render_mode == "human":
            self.render()
        obs = self._observation(row[out["obs"]].astype(np.float32), extra)
        return obs, float(row[out["reward"].start]), bool(row[out["terminated"].start]), False, info

    def _task_info(self, metrics):
        cover, pos_error, angle_error, success = metrics
        return {
            "coverage": float(cover),
            "pos_error": float(pos_error),
            "angle_error": float(angle_error),
            "is_success": bool(success),
            "rho": self.rho,
        }

    # --- state access ----------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """The current configuration (nq,): pusher x, y, block x, y[, theta]; m, rad."""
        return self._kernel.layout.unpack_state(self._state)[0].copy()

    @property
    def sigma(self) -> np.ndarray:
        """The solver's log-domain variables from the last step (its warm start)."""
        return self._kernel.layout.unpack_state(self._state)[1].copy()

    @property
    def goal(self) -> np.ndarray:
        """The goal pose (x, y, theta)."""
        return self._kernel.layout.unpack_state(self._state)[2].copy()

    def _checked_state(self, value):
        q = np.asarray(value, dtype=np.float64)
        if q.shape != (self.params.nq,):
            raise ValueError(f"reset_to_state must have shape ({self.params.nq},), got shape {q.shape}: {value!r}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"reset_to_state must be finite, got {value!r}")
        return q

    def _checked_goal(self, value):
        goal = np.asarray(value, dtype=np.float64)
        fixed = None if self.params.rotation else self.params.fixed_angle
        if goal.shape == (2,) and fixed is not None:
            goal = np.append(goal, fixed)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"goal must be a finite (x, y, theta){'' if fixed is None else ' or (x, y)'}, got {value!r}")
        if fixed is not None and not math.isclose(goal[2], fixed, abs_tol=1e-9):
            raise ValueError(f"goal angle must be the block's fixed angle {fixed} without rotation, got {goal[2]}")
        return goal

    # --- pickling ------------------------------------------------------------------
    def __getstate__(self):
        """Everything but the compiled kernel and the matplotlib objects (rebuilt on load)."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("_kernel", "_renderers", "_window", "_image")}
        state["_key"] = None if self._key is None else np.asarray(self._key)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._kernel = kernel(self.params, self.config, self.obs_type)
        self._renderers = {}
        if self._key is not None:
            self._key = jax.numpy.asarray(self._key)

    # --- rendering -----------------------------------------------------------------
    def _draw(self, size):
        from .rendering import Renderer, block_pose

        if size not in self._renderers:
            self._renderers[size] = Renderer(size)
        q = self.q
        forces = self._forces if self.draw_forces else None
        return self._renderers[size].render(self.params, block_pose(self.params, q), q[:2], self.goal, forces)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        frame = self._draw(512)
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if getattr(self, "_window", None) is None:
            self._window = plt.figure("LogPush")
            self._image = self._window.add_subplot().imshow(frame)
            self._image.axes.set_axis_off()
        self._image.set_data(frame)
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self):
        if getattr(self, "_window", None) is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window)
            self._window = None
