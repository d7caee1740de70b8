"""Contact with the world (walls and disk obstacles) against physics, and the presets
without them stepping exactly as before."""
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from logpush_env import functional as F
from logpush_env.params import PRESETS, gym_arena_walls, preset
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


def test_the_gym_arena_walls_option_holds_the_block_in_the_arena():
    """``walls=True`` puts gym-pusht's arena walls into the env's model (default: none, and a
    bad value is refused by name).  Through the env's physics, pusht_gym in the arena pushed
    for 40 steps towards each wall and corner from 16 starts (block 20 cm from the wall at
    random angles, pusher behind it): most blocks reach their wall (some turn off the pusher
    first), and no block corner (the outline, not the model's hull) ever crosses a wall by
    more than 0.1 mm."""
    import gymnasium
    import pytest

    from logpush_env.coverage import outline

    assert gymnasium.make("logpush_env/PushTGym-v0").unwrapped.params.walls == ()
    with pytest.raises(ValueError, match="walls must be True or False, got 'yes'"):
        gymnasium.make("logpush_env/PushTGym-v0", walls="yes")
    params = gymnasium.make("logpush_env/PushTGym-v0", walls=True).unwrapped.params
    assert params.walls == gym_arena_walls()
    rng = np.random.default_rng(2)
    starts, actions = [], []
    for nx, ny, d in params.walls:
        n, t = np.array([nx, ny]), np.array([-ny, nx])
        for along in (-0.15, 0.0, 0.15, 0.3):
            block = (d + 0.2) * n + along * t + 0.04 * np.array([1.0, 1.0])  # the arena is off centre
            starts.append(np.concatenate([block + 0.17 * n, block, rng.uniform(-np.pi, np.pi, 1)]))
            actions.append(-n + (0.5 * t if along > 0.1 else 0.0))
    physics = jax.jit(jax.vmap(lambda q, sigma, a: F.substepped(params, q, F.command(params, q, a), sigma)[:2]))
    q, sigma = jnp.asarray(np.stack(starts)), jnp.zeros((len(starts), params.n_rows))
    corners = np.asarray(outline(params.boxes))
    normals, offsets = np.array([w[:2] for w in params.walls]), np.array([w[2] for w in params.walls])
    nearest = np.full(len(starts), np.inf)  # m, each block's least gap to its own wall
    for _ in range(40):
        q, sigma = physics(q, sigma, jnp.asarray(np.stack(actions)))
        qs = np.asarray(q)
        c, s = np.cos(qs[:, 4:5]), np.sin(qs[:, 4:5])
        world = np.stack([c * corners[:, 0] - s * corners[:, 1] + qs[:, 2:3],
                          s * corners[:, 0] + c * corners[:, 1] + qs[:, 3:4]], axis=-1)
        gaps = world @ normals.T - offsets  # (starts, corners, walls), m
        assert gaps.min() > -1e-4, gaps.min()
        own = gaps.min(axis=1)[np.arange(len(starts)), np.repeat(np.arange(len(params.walls)), 4)]
        nearest = np.minimum(nearest, own)
    assert (nearest < 1e-3).sum() >= 12, nearest  # most blocks were pressed on their wall
