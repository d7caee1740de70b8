"""System identification: LogPush's model parameters fitted to recorded transitions by
gradient descent through the differentiable step (optax).

A recording is a set of episodes: states ``qs`` (T+1, nq) in LogPush's frame and the
actions (T, 2) in [-1, 1] that drove them.  The model's prediction of a window of K
steps from a recorded state replays the recorded actions through LogPush's own command
(``functional.command``) and step, as LogPush's env would; the loss is the mean over
windows and steps of the squared block-position error in mm and angle error in degrees.
The fitted parameters are unconstrained numbers mapped to the model (``FIT_MAPS``:
log for the positive ones), so Adam's steps are relative.  Its gradients are the step's
implicit-function gradients with respect to the parameters.
"""
from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import functional as F
from .dynamics import step as physics_step
from .params import ModelParams

# parameter -> (model value from the free number, free number from the model value)
FIT_MAPS = {
    "k_a": (jnp.exp, math.log),
    "inertia": (jnp.exp, math.log),
    "mass": (jnp.exp, math.log),
    "rho": (jnp.exp, math.log),
    "mu": (jnp.abs, float),
    "com_y": (lambda x: 0.01 * x, lambda v: 100.0 * v),  # in cm, so that its steps compare with the others'
}
ANGLE_WEIGHT = 1.0  # loss weight of a degree against a millimetre


class Recording(NamedTuple):
    """Episodes of recorded transitions: lists of qs (T+1, nq) and actions (T, 2)."""

    qs: list
    actions: list

    def windows(self, length: int, keep=None):
        """All windows of ``length`` steps: starts (W, nq), actions (W, length, 2), the
        recorded states after each step (W, length, nq).  ``keep(q) -> bool``: only the
        windows all of whose states it keeps."""
        starts, actions, after = [], [], []
        for qs, acts in zip(self.qs, self.actions):
            kept = np.ones(len(qs), bool) if keep is None else np.array([bool(keep(q)) for q in qs])
            for t in range(len(acts) - length + 1):
                if not kept[t : t + length + 1].all():
                    continue
                starts.append(qs[t])
                actions.append(acts[t : t + length])
                after.append(qs[t + 1 : t + 1 + length])
        if not starts:
            raise ValueError(f"no episode of the recording is {length} steps long")
        return np.array(starts), np.array(actions), np.array(after)

    def split(self, held_out: float = 0.25, seed: int = 0):
        """(fit, held-out) recordings, whole episodes in each (``held_out``: their share)."""
        order = np.random.default_rng(seed).permutation(len(self.qs))
        n_out = max(1, int(round(held_out * len(order))))
        pick = lambda idx: Recording([self.qs[i] for i in idx], [self.actions[i] for i in idx])  # noqa: E731
        return pick(order[n_out:]), pick(order[:n_out])

    def save(self, path) -> None:
        lengths = np.array([len(a) for a in self.actions])
        np.savez_compressed(path, qs=np.concatenate(self.qs), actions=np.concatenate(self.actions), lengths=lengths)

    @classmethod
    def load(cls, path) -> "Recording":
        with np.load(path) as data:
            lengths, qs, actions = data["lengths"], data["qs"], data["actions"]
        q_ends, a_ends = np.cumsum(lengths + 1), np.cumsum(lengths)
        return cls(np.split(qs, q_ends[:-1]), np.split(actions, a_ends[:-1]))


def with_values(params: ModelParams, names, free) -> ModelParams:
    """``params`` with the parameters ``names`` set from the free numbers ``free`` (len(names),)."""
    return params.replace(**{name: FIT_MAPS[name][0](free[i]) for i, name in enumerate(names)})


def free_values(params: ModelParams, names) -> np.ndarray:
    """The free numbers of the parameters ``names`` of ``params`` (inverse of ``with_values``)."""
    return np.array([FIT_MAPS[name][1](float(getattr(params, name))) for name in names])


def rollout(params: ModelParams, start, actions):
    """States (K, nq) after each of ``actions`` (K, 2) from ``start`` (nq,), through LogPush's command and step."""

    def one(carry, action):
        q, sigma = carry
        result = physics_step(params, q, F.command(params, q, action), sigma)
        return (result.q_next, result.sigma), result.q_next

    _, qs = jax.lax.scan(one, (start, jnp.zeros(params.n_rows)), actions)
    return qs


def pose_errors(predicted, recorded):
    """Block position error (mm) and angle error (deg, wrapped) of states (..., nq)."""
    position = 1e3 * jnp.linalg.norm(predicted[..., 2:4] - recorded[..., 2:4], axis=-1)
    diff = predicted[..., 4] - recorded[..., 4]
    angle = jnp.degrees(jnp.abs(jnp.arctan2(jnp.sin(diff), jnp.cos(diff))))
    return position, angle


def window_loss(params: ModelParams, starts, actions, after):
    """Mean over windows and steps of position error^2 (mm^2) + ANGLE_WEIGHT angle error^2 (deg^2)."""
    predicted = jax.vmap(partial(rollout, params))(starts, actions)
    diff = predicted[..., 4] - after[..., 4]
    position2 = 1e6 * jnp.sum((predicted[..., 2:4] - after[..., 2:4]) ** 2, axis=-1)
    angle2 = jnp.degrees(jnp.arctan2(jnp.sin(diff), jnp.cos(diff))) ** 2
    return jnp.mean(position2 + ANGLE_WEIGHT * angle2)


@partial(jax.jit, static_argnames=("names",))
def _loss_of_free(free, params, names, starts, actions, after):
    return window_loss(with_values(params, names, free), starts, actions, after)


def loss_and_gradient(params: ModelParams, names, free, starts, actions, after):
    """The window loss at the free numbers ``free`` of ``names`` and its gradient with respect to them."""
    return jax.value_and_grad(_loss_of_free)(jnp.asarray(free), params, tuple(names), starts, actions, after)


def prediction_errors(params: ModelParams, recording: Recording, length: int, keep=None) -> dict:
    """Mean and median block errors after ``length`` predicted steps over every window of the
    recording (those that ``keep`` keeps, see ``Recording.windows``)."""
    starts, actions, after = recording.windows(length, keep)
    predicted = jax.jit(jax.vmap(partial(rollout, params)))(starts, actions)
    position, angle = pose_errors(predicted[:, -1], after[:, -1])
    return {"steps": length, "windows": len(starts), "position_mm_mean": float(jnp.mean(position)),
            "position_mm_median": float(jnp.median(position)), "angle_deg_mean": float(jnp.mean(angle)),
            "angle_deg_median": float(jnp.median(angle))}


def fit(params: ModelParams, names, recording: Recording, length: int = 10, iterations: int = 200,
        learning_rate: float = 0.05, batch: int = 256, seed: int = 0, keep=None, progress: bool = True):
    """Adam on the window loss over the parameters ``names`` of ``params``, from their values in
    ``params``, on minibatches of ``batch`` windows of ``length`` steps (those that ``keep``
    keeps).  Returns the fitted params and the history [(iteration, loss)]."""
    import optax
    from tqdm import tqdm

    unknown = [n for n in names if n not in FIT_MAPS]
    if unknown:
        raise ValueError(f"cannot fit {unknown}; fittable parameters: {sorted(FIT_MAPS)}")
    starts, actions, after = recording.windows(length, keep)
    free = jnp.asarray(free_values(params, names))
    optimiser = optax.adam(learning_rate)
    state = optimiser.init(free)
    rng = np.random.default_rng(seed)
    history = []
    bar = tqdm(range(iterations), desc="calibrate", unit="it", disable=not progress)
    for it in bar:
        pick = rng.choice(len(starts), size=min(batch, len(starts)), replace=False)
        loss, grad = loss_and_gradient(params, names, free, starts[pick], actions[pick], after[pick])
        updates, state = optimiser.update(grad, state)
        free = optax.apply_updates(free, updates)
        history.append((it, float(loss)))
        bar.set_postfix(loss=f"{float(loss):.3g}")
    return with_values(params, names, free), history


class RandomPusher:
    """A scripted pusher for recordings: every ``segment`` steps it picks a random aim
    point within ``reach`` (m) of the block's centre and heads for it (and through it), at
    full speed with some noise, so that episodes hold approaches, pushes that slide and
    turn the block, and losses of contact.  Reads the env's ``unwrapped.q``."""

    def __init__(self, env, seed: int = 0, segment: int = 15, reach: float = 0.08, noise: float = 0.3):
        self.env, self.segment, self.reach, self.noise = env, segment, reach, noise
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        self._steps, self._aim = 0, None

    def act(self, obs=None) -> np.ndarray:
        q = self.env.unwrapped.q
        if self._steps % self.segment == 0:
            self._aim = self.rng.uniform(-self.reach, self.reach, 2)
        self._steps += 1
        heading = q[2:4] + self._aim - q[:2]
        action = heading / max(np.linalg.norm(heading), 1e-9) + self.noise * self.rng.standard_normal(2)
        return np.clip(action, -1.0, 1.0)


def record(env, controller, seeds, max_steps: int = 100, progress: bool = False) -> Recording:
    """Episodes of ``controller`` (``reset()``, ``act(obs)``) in ``env`` from the resets of
    ``seeds``: the states ``env.unwrapped.q`` and the actions, as a Recording."""
    from tqdm import tqdm

    qs, actions = [], []
    for seed in tqdm(list(seeds), desc="record", unit="episode", disable=not progress):
        obs, _ = env.reset(seed=int(seed))
        controller.reset()
        states, acts = [env.unwrapped.q], []
        for _ in range(max_steps):
            action = np.asarray(controller.act(obs), float).reshape(2)
            obs, _, terminated, truncated, _ = env.step(action)
            states.append(env.unwrapped.q)
            acts.append(action)
            if terminated or truncated:
                break
        qs.append(np.array(states))
        actions.append(np.array(acts))
    return Recording(qs, actions)
