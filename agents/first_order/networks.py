"""Actor, critic and the running observation normaliser (float64, like the physics, so that
gradients through the whole window can be checked against finite differences).

Observations are the env's ``state`` rows (n_obs,), m (and cos/sin of angles); actions are
in (-1, 1)^2 (tanh)."""
from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp

ACTIVATION = {"tanh": jnp.tanh, "elu": jax.nn.elu}
NORM_CLIP = 5.0  # normalised observations are clipped to [-5, 5]
NORM_EPS = 1e-8


class Normalizer(NamedTuple):
    """Running mean and variance (n_obs,) of observations and the count behind them."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array

    @classmethod
    def create(cls, n_obs: int) -> "Normalizer":
        return cls(jnp.zeros(n_obs), jnp.ones(n_obs), jnp.asarray(1e-4, dtype=float))

    def __call__(self, obs):
        """``obs`` (..., n_obs) standardised and clipped."""
        return jnp.clip((obs - self.mean) / jnp.sqrt(self.var + NORM_EPS), -NORM_CLIP, NORM_CLIP)

    def update(self, batch) -> "Normalizer":
        """The statistics merged with a batch (..., n_obs) (parallel mean/variance update)."""
        batch = jax.lax.stop_gradient(batch).reshape(-1, self.mean.shape[0])
        n = batch.shape[0]
        mean, var = batch.mean(0), batch.var(0)
        total = self.count + n
        delta = mean - self.mean
        m2 = self.var * self.count + var * n + delta**2 * self.count * n / total
        return Normalizer(self.mean + delta * n / total, m2 / total, total)


class MLP(eqx.Module):
    """Dense layers of widths ``hidden`` with ``activation`` between them, linear output."""

    layers: tuple
    activation: str = eqx.field(static=True)

    def __init__(self, n_in: int, n_out: int, hidden, activation: str, key):
        sizes = (n_in, *hidden, n_out)
        keys = jax.random.split(key, len(sizes) - 1)
        self.layers = tuple(eqx.nn.Linear(a, b, key=k, dtype=jnp.float64) for a, b, k in zip(sizes, sizes[1:], keys))
        self.activation = activation

    def __call__(self, x):
        """One input (n_in,) to one output (n_out,)."""
        for layer in self.layers[:-1]:
            x = ACTIVATION[self.activation](layer(x))
        return self.layers[-1](x)


class Actor(eqx.Module):
    """Mean of the pre-tanh Gaussian from the normalised observation, and a learnt log std (2,)."""

    mlp: MLP
    log_std: jax.Array

    def __init__(self, n_obs: int, hidden, activation: str, log_std_init: float, key):
        self.mlp = MLP(n_obs, 2, hidden, activation, key)
        self.log_std = jnp.full(2, log_std_init, dtype=float)  # strongly typed, as the updates leave it

    def mean(self, x):
        """Pre-tanh mean (..., 2) of normalised observations x (..., n_obs)."""
        return jax.vmap(self.mlp)(x) if x.ndim == 2 else self.mlp(x)

    def sample(self, x, noise, stochastic: bool):
        """Actions (N, 2) in (-1, 1): tanh(mean + std * noise) (reparameterised), or tanh(mean)."""
        mean = self.mean(x)
        return jnp.tanh(mean + jnp.exp(self.log_std) * noise) if stochastic else jnp.tanh(mean)


class Critic(eqx.Module):
    """State value V (N,) of normalised observations (N, n_obs): the network's output times
    1 / (1 - gamma), so that it learns a mean reward per step (values of discounted sums are
    about 1 / (1 - gamma) = 100 rewards: out of reach of Adam's steps from an output near 0)."""

    mlp: MLP
    horizon: float = eqx.field(static=True)

    def __init__(self, n_obs: int, hidden, activation: str, gamma: float, key):
        self.mlp = MLP(n_obs, 1, hidden, activation, key)
        self.horizon = 1.0 / max(1.0 - gamma, 1e-3)

    def __call__(self, x):
        return self.horizon * jax.vmap(self.mlp)(x)[:, 0]
