"""Contact with the world (walls and disk obstacles) against physics, and the presets
without them stepping exactly as before."""
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from logpush_env import functional as F
from logpush_env.params import PRESETS, preset
from logpush_env.scripted import push_actions, push_start

REFERENCE = Path(__file__).parent / "data" / "presets_before_walls.npz"
STEPS = 12
_STARTS = ((0.0, 0.0), (0.3, 0.04), (-0.5, -0.06), (1.0, 0.02))  # (angle rad, offset m) of push_start


def _trajectories_of(params):
    """q (STEPS + 1, 4, nq), sigma, forces, iterations, residual and converged per step of four
    warm-started pushes through the env's physics (``functional.command``, ``substepped``)."""
    angles = [a if params.rotation else params.fixed_angle for a, _ in _STARTS]
    q = jnp.asarray(np.stack([push_start(params, a, o, standoff=0.005) for a, (_, o) in zip(angles, _STARTS)]))
    wobble = np.random.default_rng(0).uniform(-0.5, 0.5, (STEPS, len(_STARTS), 2))
    actions = np.stack([push_actions(a, STEPS) for a in angles], axis=1) + wobble
    physics = jax.jit(jax.vmap(lambda q, sigma, a: F.substepped(params, q, F.command(params, q, a), sigma)))
    sigma = jnp.zeros((len(_STARTS), params.n_rows))
    out = {k: [] for k in ("q", "sigma", "forces", "iterations", "residual", "converged")}
    out["q"].append(q)
    for a in actions:
        q, sigma, *rest = physics(q, sigma, jnp.asarray(a))
        for key, value in zip(out, (q, sigma, *rest)):
            out[key].append(value)
    return {k: np.stack([np.asarray(x) for x in v]) for k, v in out.items()}


def reference_trajectories():
    """``_trajectories_of`` every preset, keyed ``<preset>/<name>``."""
    return {f"{name}/{k}": v for name in PRESETS for k, v in _trajectories_of(preset(name)).items()}


def test_presets_without_walls_step_exactly_as_before_walls_existed():
    """Every preset's pushes, forces, solver counts and Jacobian against those stored before
    walls and obstacles were added: bit for bit under the flags the reference was made with
    (the suite's XLA flags), to rounding under others."""
    stored = np.load(REFERENCE)
    exact = str(stored["xla_flags"]) == os.environ.get("XLA_FLAGS", "")
    for key, value in reference_trajectories().items():
        if exact or value.dtype != np.float64:
            np.testing.assert_array_equal(value, stored[key], err_msg=key)
        else:
            np.testing.assert_allclose(value, stored[key], rtol=1e-10, atol=1e-13, err_msg=key)
