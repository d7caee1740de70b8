"""Domain randomisation in the batched env: each copy's parameters drawn in their ranges at
its reset, and each copy stepped with its own model."""
import numpy as np
import pytest

from logpush_env.compiled import PARAM_FIELDS
from logpush_env.params import preset
from logpush_env.randomisation import check_ranges, parse_ranges
from logpush_env.vector_env import BatchedEnv, make_batched
from logpush_env import functional as F

RANGES = {"k_a": (1200.0, 1800.0), "inertia": (0.007, 0.0095), "com_y": (-0.009, -0.003), "rho": (2e-5, 6e-5)}


def test_draws_stay_in_their_ranges_and_are_redrawn_at_reset():
    env = make_batched("pusht_gym", 6, randomise=RANGES, randomise_seed=1)
    env.seed(0)
    env.reset()
    drawn = env.copy_vectors.copy()
    for name, (low, high) in RANGES.items():
        column = drawn[:, PARAM_FIELDS.index(name)]
        assert np.all((column >= low) & (column <= high)) and len(set(column)) == 6, name
    untouched = [f for f in PARAM_FIELDS if f not in RANGES]
    base = preset("pusht_gym")
    for name in untouched:
        assert np.all(drawn[:, PARAM_FIELDS.index(name)] == float(getattr(base, name))), name
    mask = np.array([True, False, True, False, False, False])
    env.reset(mask)
    ranged = [PARAM_FIELDS.index(name) for name in RANGES]
    assert np.all(env.copy_vectors[~mask] == drawn[~mask])
    assert np.all(env.copy_vectors[mask][:, ranged] != drawn[mask][:, ranged])


def test_each_copy_steps_with_its_own_model():
    """Copy i of a randomised env moves exactly as an env built with copy i's parameters."""
    env = make_batched("pusht_gym", 3, randomise=RANGES, randomise_seed=2)
    env.seed(5)
    env.reset()
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (6, 3, 2))
    start = np.asarray(env.states).copy()
    for a in actions:
        out = env.step(a)
    for i in range(3):
        params = env.kernel.params(env.copy_vectors[i])
        single = BatchedEnv(params, F.Config(), 1)
        single.seed(5 + i)
        single.reset()
        np.testing.assert_array_equal(np.asarray(single.states)[0], start[i])
        for a in actions:
            single_out = single.step(a[i : i + 1])
        np.testing.assert_allclose(np.asarray(single.states)[0], np.asarray(env.states)[i], atol=1e-12)
        assert single_out["coverage"][0] == pytest.approx(out["coverage"][i], abs=1e-12)
    assert len({round(float(c), 9) for c in out["coverage"]}) == 3


def test_bad_ranges_are_named():
    params = preset("pusht_gym")
    for bad, match in (({"gravity": (0, 1)}, "gravity"), ({"k_a": (10.0, 5.0)}, "low <= high"),
                       ({"rho": (0.0, 1e-4)}, "> 0"), ({"mu": (0.1, 0.5)}, "no friction"),
                       ({"com_x": (float("nan"), 0.0)}, "finite"), ({"k_a": 5.0}, "range")):
        with pytest.raises(ValueError, match=match):
            check_ranges(params, bad)
    assert check_ranges(preset("pusht"), {"mu": (0.3, 0.6)}) == {"mu": (0.3, 0.6)}
    assert parse_ranges(["k_a=1200:1800", "com_y=-0.009:-0.003"]) == {"k_a": (1200.0, 1800.0), "com_y": (-0.009, -0.003)}
    with pytest.raises(ValueError, match="NAME=LOW:HIGH"):
        parse_ranges(["k_a=1200"])
