"""The bridge to gym-pusht (pymunk), the push-T that Diffusion Policy and LeRobot score in.

gym-pusht's T (bar 120 x 30 px, stem 30 x 90 px) and disk (radius 15 px) are LogPush's at
``SCALE`` = 600 px per m.  Its block frame has its origin at the bar's outer edge centre
with the stem along +y; LogPush's has its origin at the T's area centroid with the stem
along -y.  So the frame map is a point reflection (a rotation by pi, which keeps angles)
through the gym-pusht goal T's area centroid, scaled by 1/600:

    LogPush point  p = -(P - C) / 600,       C = gym goal origin + R(pi/4) (0, CENTROID_PX)
    LogPush block  (x, y) = -(X + R(theta) (0, CENTROID_PX) - C) / 600,   angle theta (same)

Its agent is a kinematic disk that a PD law (kp 100, kv 20, ten 10 ms substeps per
0.1 s step) drives toward an absolute target.  The action adapter (``land``, default)
inverts that linear map: it picks the target that puts the agent exactly on the position
LogPush commands, ``clip(p + u_max * a, +-pusher_bound)``; ``target`` passes the
commanded position as the target (the plain user's adapter, which lags).  The adapter
reads only what a gym-pusht policy sees: the agent's position from gym-pusht's observation
(``state`` or ``pixels_agent_pos``) and its velocity carried forward through the PD law
from the targets already sent (the agent starts at rest), never ``info["vel_agent"]``.

``GymPushTEnv`` has LogPush push-T's spaces, steps gym-pusht underneath and takes its
success, coverage and reward from gym-pusht's own ``info``; its ``q``, ``goal``,
``params`` and ``rho`` are what the planners plan with.  gym-pusht is imported only when
the env is built (the optional extra ``gym``).
"""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .env import check_action, check_rho, observation_space
from .gym_frame import (
    CENTRE_PX,
    SCALE,
    WALLS_PX,
    _rot,
    points_to_gym,
    pose_to_logpush,
    state_to_gym,
)
from .params import GOAL_ANGLE, preset

ADAPTERS = ("land", "target")
OBS_TYPES = ("state", "environment_state_agent_pos", "pixels", "gym_pixels")


def wall_clearance(q, boxes) -> float:
    """The smallest distance (m) from the block's outline corners at ``q`` (LogPush's frame)
    to gym-pusht's walls, which stop the block (LogPush's model has no walls)."""
    from .coverage import outline

    c, s = math.cos(q[4]), math.sin(q[4])
    corners = points_to_gym(outline(boxes) @ np.array([[c, -s], [s, c]]).T + np.asarray(q[2:4], float))
    low, high = WALLS_PX
    return float(min((corners - low).min(), (high - corners).min())) / SCALE


def place(world, state_px) -> None:
    """Put gym-pusht's agent (at rest) and block exactly at ``state_px`` (px, rad): the angle
    first, since pymunk turns a body about its centre of gravity (gym-pusht's own
    ``reset_to_state`` sets the position first, which moves the T), then one 10 ms substep,
    as its reset does."""
    world.agent.position = tuple(float(v) for v in state_px[:2])
    world.agent.velocity = (0.0, 0.0)
    world.block.angle = float(state_px[4])
    world.block.position = tuple(float(v) for v in state_px[2:4])
    world.space.step(world.dt)


def world_frames(qs, size: int = 96) -> np.ndarray:
    """gym-pusht's own frames (T, size, size, 3) uint8 of LogPush configurations ``qs`` (T, 5),
    each drawn by gym-pusht with its agent and block placed there."""
    world = _make_world("state")
    world.reset(seed=0)
    world.observation_width = world.observation_height = int(size)
    frames = []
    for q in np.atleast_2d(qs):
        place(world, state_to_gym(q))
        frames.append(world._render())
    world.close()
    return np.array(frames, np.uint8)


def pd_substeps(x, v, target, kp: float, kv: float, dt: float, substeps: int) -> tuple:
    """gym-pusht's agent over one step, per axis (px, px/s): each substep
    v += (kp (target - x) + kv (0 - v)) dt, then x += v dt (pymunk's kinematic body);
    returns (x, v) at the end."""
    for _ in range(substeps):
        v = v + (kp * (target - x) + kv * (0.0 - v)) * dt
        x = x + v * dt
    return x, v


def pd_coefficients(kp: float, kv: float, dt: float, substeps: int) -> tuple:
    """(a, b, c) with x_end = a x + b v + c target, per axis, for gym-pusht's agent (``pd_substeps``)."""
    def end(x, v, target):
        return pd_substeps(x, v, target, kp, kv, dt, substeps)[0]

    c = end(0.0, 0.0, 1.0)
    return end(1.0, 0.0, 0.0), end(0.0, 1.0, 0.0), c


def adapter_target(desired_px, agent_px, agent_velocity_px, coefficients) -> np.ndarray:
    """The PD target (px) that lands gym-pusht's agent on ``desired_px`` at the end of the step."""
    a, b, c = coefficients
    return (np.asarray(desired_px, float) - a * np.asarray(agent_px, float) - b * np.asarray(agent_velocity_px, float)) / c


class GymPushTEnv(gym.Env):
    """gym-pusht's PushT with LogPush push-T's observation and action spaces.

    Action: Box(-1, 1, (2,)), as LogPush's (the commanded pusher displacement is
    ``u_max * action``, m); the ``adapter`` turns it into gym-pusht's absolute target.
    Observations (``obs_type``): ``state`` (LogPush's: pusher x, y, block x, y, cos, sin;
    float32, m), ``environment_state_agent_pos`` (LogPush's block outline and pusher, m),
    ``pixels`` (LogPush's 96 x 96 frame of the mapped state) or ``gym_pixels``
    (gym-pusht's own 96 x 96 frame, of its ``pixels_agent_pos`` observation).  Each is made
    from gym-pusht's own observation only (``state``, or ``pixels_agent_pos``).  Reward, ``coverage`` and ``is_success`` are
    gym-pusht's (coverage > 0.95); ``pos_error`` (m) and ``angle_error`` (rad) are
    LogPush's, of the mapped pose; ``gym_state`` is gym-pusht's own state (agent x, y,
    block X, Y, theta; px, rad).  ``model``: the LogPush preset (or a ModelParams) the
    planners plan with (``params``), at ``rho`` (N m).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, obs_type: str = "state", adapter: str = "land", model="pusht", rho: float | None = None,
                 render_mode: str | None = None):
        if obs_type not in OBS_TYPES:
            raise ValueError(f"unknown obs_type {obs_type!r}; choose one of {OBS_TYPES}")
        if adapter not in ADAPTERS:
            raise ValueError(f"unknown adapter {adapter!r}; choose one of {ADAPTERS}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; choose one of {self.metadata['render_modes']}")
        from .functional import Config

        self.params = preset(model) if isinstance(model, str) else model
        if not self.params.rotation:
            raise ValueError(f"the gym-pusht bridge needs a model with rotation, got {self.params.name!r}")
        if rho is not None:
            self.set_rho(rho)
        self.config = Config("coverage", False, 0.95)
        self.obs_type, self.adapter, self.render_mode = obs_type, adapter, render_mode
        self.world = _make_world(obs_type)
        self.substeps = int(round(1 / (self.world.dt * self.world.control_hz)))
        self.coefficients = pd_coefficients(self.world.k_p, self.world.k_v, self.world.dt, self.substeps)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = (self.world.observation_space["pixels"] if obs_type == "gym_pixels"
                                  else observation_space(self.params, self.config, obs_type))
        self.goal = np.array([0.0, 0.0, GOAL_ANGLE])
        self.q = np.zeros(5)
        self.agent_px, self.velocity_px = np.zeros(2), np.zeros(2)  # as the adapter knows them

    @property
    def rho(self) -> float:
        return float(self.params.rho)

    def set_rho(self, rho: float) -> None:
        """The rho (N m) of the model the planners plan with; the world has none."""
        self.params = self.params.replace(rho=check_rho(rho))

    def reset(self, *, seed=None, options=None):
        """gym-pusht's reset (its own random start for ``seed``); ``options``: ``reset_to_state``
        (LogPush q (5,), mapped to gym-pusht's state and placed exactly) or ``rho`` (N m)."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"reset_to_state", "rho"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: ['reset_to_state', 'rho']")
        if "rho" in options:
            self.set_rho(options["rho"])
        obs, info = self.world.reset(seed=seed)
        if "reset_to_state" in options:
            q = np.asarray(options["reset_to_state"], float)
            if q.shape != (5,) or not np.all(np.isfinite(q)):
                raise ValueError(f"reset_to_state must be a finite q of shape (5,), got {options['reset_to_state']!r}")
            obs, info = self._place(state_to_gym(q))
        self.velocity_px = np.zeros(2)  # gym-pusht's agent is made anew at rest
        self._read(obs, info)
        info = self._info(info, coverage=float(self.world._get_coverage()), success=False)
        return self._observation(obs), info

    def _place(self, state_px):
        place(self.world, state_px)
        return self.world.get_obs(), self.world._get_info()

    def step(self, action):
        action = check_action(action)
        bound = self.params.pusher_bound
        desired = np.clip(self.q[:2] + np.clip(action, -1.0, 1.0) * self.params.u_max, -bound, bound)
        target = points_to_gym(desired)
        if self.adapter == "land":
            target = adapter_target(target, self.agent_px, self.velocity_px, self.coefficients)
        world = self.world
        self.velocity_px = pd_substeps(self.agent_px, self.velocity_px, np.asarray(target, float), world.k_p, world.k_v,
                                       world.dt, self.substeps)[1]
        self.last_target = np.asarray(target, float)  # what gym-pusht was sent (px)
        obs, reward, terminated, truncated, info = self.world.step(target)
        self._read(obs, info)
        info = self._info(info, coverage=float(info["coverage"]), success=bool(info["is_success"]))
        return self._observation(obs), float(reward), bool(terminated), bool(truncated), info

    def _read(self, world_obs, info) -> None:
        """The agent's position (px) from gym-pusht's observation, for the adapter and the
        policy's observation; the mapped state ``q`` from its info (the planners' and the
        metrics' state)."""
        self.agent_px = np.array(world_obs["agent_pos"] if isinstance(world_obs, dict) else world_obs[:2], float)
        self.q = np.concatenate([(CENTRE_PX - info["pos_agent"]) / SCALE, pose_to_logpush(info["block_pose"])])

    def _info(self, world_info, coverage: float, success: bool) -> dict:
        q, goal = self.q, self.goal
        diff = q[4] - goal[2]
        return {
            "coverage": coverage,
            "is_success": success,
            "pos_error": math.hypot(q[2] - goal[0], q[3] - goal[1]),
            "angle_error": float(abs(math.atan2(math.sin(diff), math.cos(diff)))),
            "rho": self.rho,
            "gym_state": np.concatenate([world_info["pos_agent"], world_info["block_pose"]]),
        }

    def _observation(self, world_obs):
        if self.obs_type == "gym_pixels":
            return world_obs["pixels"]
        q = np.concatenate([(CENTRE_PX - world_obs[:2]) / SCALE, pose_to_logpush(world_obs[2:5])])
        if self.obs_type == "state":
            return np.array([q[0], q[1], q[2], q[3], math.cos(q[4]), math.sin(q[4])], np.float32)
        if self.obs_type == "pixels":
            from .raster import render_frames

            return render_frames(self.params, q[None], self.goal)[0]
        from .coverage import outline

        corners = outline(self.params.boxes) @ _rot(q[4]).T + q[2:4]
        return {"environment_state": corners.reshape(-1), "agent_pos": q[:2].copy()}

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        return self.world.render()

    def close(self):
        self.world.close()


def _make_world(obs_type: str):
    """gym-pusht's env (unwrapped): state observations, or its pixels for ``gym_pixels``."""
    try:
        from gym_pusht.envs.pusht import PushTEnv
    except ImportError as error:
        raise ImportError("the gym-pusht bridge needs gym-pusht: pip install 'logpush[gym]' "
                          "(gym-pusht with pymunk < 7)") from error
    return PushTEnv(obs_type="pixels_agent_pos" if obs_type == "gym_pixels" else "state", render_mode="rgb_array")
