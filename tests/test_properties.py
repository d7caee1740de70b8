"""Robustness over random states (penetrating ones included) and random in-box actions."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from logpush_env.params import preset

MIN_CONVERGED = 0.999
PRESETS = {name: preset(name) for name in ("box", "pusht_norot", "pusht")}
PRESETS["pusht_smoothed"] = preset("pusht", smoothing=0.002)

coordinate = st.floats(-0.3, 0.3, allow_nan=False)
offset = st.floats(-0.2, 0.2, allow_nan=False)  # pusher relative to block: often penetrating
angle = st.floats(-math.pi, math.pi, allow_nan=False)
action = st.floats(-1.0, 1.0, allow_nan=False)
log_rho = st.floats(-6.0, -2.0, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(
    name=st.sampled_from(sorted(PRESETS)),
    block=st.tuples(coordinate, coordinate),
    rel=st.tuples(offset, offset),
    theta=angle,
    a=st.tuples(action, action),
    log10_rho=log_rho,
)
def test_every_step_is_finite_and_converges(jit_step, name, block, rel, theta, a, log10_rho):
    params = PRESETS[name].replace(rho=10.0**log10_rho)
    q = np.array([block[0] + rel[0], block[1] + rel[1], *block] + ([theta] if params.rotation else []))
    u = np.array(a) * params.u_max
    r = jit_step(params, q, u)
    assert np.all(np.isfinite(np.asarray(r.q_next)))
    assert np.all(np.isfinite(np.asarray(r.lam))) and np.all(np.asarray(r.lam) > 0)
    assert bool(r.converged), (q, u, params.rho, float(r.residual))


@pytest.mark.parametrize("name", sorted(PRESETS))
@pytest.mark.parametrize("rho", [1e-2, 1e-4, 1e-6])
def test_converged_fraction_over_many_random_states(batch_step, name, rho):
    """20,000 random states a preset and rho, a quarter (box) to 44% (T) of them penetrating."""
    params = PRESETS[name].replace(rho=rho)
    rng = np.random.default_rng(hash((name, rho)) % 2**32)
    n = 20_000
    block = rng.uniform(-0.25, 0.25, (n, 2))
    pusher = block + rng.uniform(-0.15, 0.15, (n, 2))
    parts = [pusher, block] + ([rng.uniform(-math.pi, math.pi, (n, 1))] if params.rotation else [])
    q = np.concatenate(parts, axis=1)
    u = rng.uniform(-1, 1, (n, 2)) * params.u_max
    r = batch_step(params, q, u)
    assert np.all(np.isfinite(np.asarray(r.q_next)))
    converged = np.asarray(r.converged).mean()
    assert converged >= MIN_CONVERGED, f"{name} rho={rho}: converged {converged:.5f}"
