"""System identification through the step: the fit loss's gradient against finite
differences, and recovery of known parameters from transitions LogPush simulated itself."""
import jax
import numpy as np
import pytest

from logpush_env import model_fit as C
from logpush_env.params import preset

NAMES = ("k_a", "mu", "inertia", "rho", "com_y")
TRUTH = preset("pusht").replace(k_a=500.0, mu=0.1, inertia=0.0083, rho=3e-5, com_y=-0.007)


def simulated(params, episodes=24, steps=12, seed=0) -> C.Recording:
    """Open-loop pushes from random starts: the pusher 1-3 cm from the T's side or bottom,
    pushing toward the block at various lever arms (so the T slides, turns and is let go)."""
    rng = np.random.default_rng(seed)
    qs, actions = [], []
    rollout = jax.jit(C.rollout)
    for _ in range(episodes):
        theta = rng.uniform(-np.pi, np.pi)
        c, s = np.cos(theta), np.sin(theta)
        side = rng.integers(2)
        local = np.array([rng.uniform(-0.07, 0.07), -0.16]) if side else np.array([-0.09, rng.uniform(-0.1, 0.0)])
        push = np.array([0.0, 1.0]) if side else np.array([1.0, 0.0])
        R = np.array([[c, -s], [s, c]])
        start = np.concatenate([R @ local, [0.0, 0.0, theta]])
        acts = np.clip(R @ push + 0.3 * rng.standard_normal((steps, 2)), -1, 1)
        acts[steps * 2 // 3 :] = -acts[steps * 2 // 3 :]  # and back: contact is lost
        qs.append(np.vstack([start, np.asarray(rollout(params, start, acts))]))
        actions.append(acts)
    return C.Recording(qs, actions)


@pytest.fixture(scope="module")
def recording():
    return simulated(TRUTH)


def test_windows_and_split(recording, tmp_path):
    starts, actions, after = recording.windows(5)
    assert starts.shape == (24 * 8, 5) and actions.shape == (24 * 8, 5, 2) and after.shape == (24 * 8, 5, 5)
    np.testing.assert_array_equal(after[0, 0], recording.qs[0][1])
    fit_set, held_out = recording.split(0.25)
    assert len(fit_set.qs) == 18 and len(held_out.qs) == 6
    recording.save(tmp_path / "r.npz")
    loaded = C.Recording.load(tmp_path / "r.npz")
    for a, b in zip(loaded.qs, recording.qs):
        np.testing.assert_array_equal(a, b)
    kept = recording.windows(5, keep=lambda q: q[4] > 0)  # only windows whose states all have theta > 0
    assert np.all(kept[0][:, 4] > 0) and np.all(kept[2][..., 4] > 0) and 0 < len(kept[0]) < len(starts)
    with pytest.raises(ValueError, match="13 steps"):
        recording.windows(13)


def test_truth_predicts_its_own_transitions(recording):
    errors = C.prediction_errors(TRUTH, recording, 10)
    assert errors["position_mm_mean"] < 1e-6 and errors["angle_deg_mean"] < 1e-6
    assert C.prediction_errors(preset("pusht"), recording, 10)["position_mm_mean"] > 1.0


def test_fit_loss_gradient_matches_finite_differences(recording):
    # 128 windows of 5 steps: the shapes of test_fit_recovers_known_parameters's minibatches,
    # so that the loss's gradient is compiled once for both
    starts, actions, after = (a[:128] for a in recording.windows(5))
    start = preset("pusht").replace(mu=0.2, com_y=-0.003)
    free = C.free_values(start, NAMES)
    loss, grad = C.loss_and_gradient(start, NAMES, free, starts, actions, after)
    for i in range(len(NAMES)):
        e = np.zeros(len(NAMES))
        e[i] = 1e-5
        up = C.loss_and_gradient(start, NAMES, free + e, starts, actions, after)[0]
        down = C.loss_and_gradient(start, NAMES, free - e, starts, actions, after)[0]
        assert float(grad[i]) == pytest.approx(float(up - down) / 2e-5, rel=2e-3, abs=1e-6 * float(loss)), NAMES[i]


def test_fit_recovers_known_parameters(recording):
    fitted, history = C.fit(preset("pusht"), NAMES, recording, length=5, iterations=120, learning_rate=0.05,
                            batch=128, progress=False)
    assert np.mean([l for _, l in history[-10:]]) < 1e-3 * history[0][1]
    assert fitted.k_a == pytest.approx(TRUTH.k_a, rel=0.1)
    assert fitted.inertia == pytest.approx(TRUTH.inertia, rel=0.1)
    assert fitted.mu == pytest.approx(TRUTH.mu, abs=0.03)
    assert fitted.com_y == pytest.approx(TRUTH.com_y, abs=1e-3)
    with pytest.raises(ValueError, match="cannot fit"):
        C.fit(preset("pusht"), ("boxes",), recording)


def test_bootstrap_spread_brackets_resampled_fits(tmp_path):
    """``calibrate --bootstrap``: each resample of the episodes is fitted from the preset toward
    the parameters that made them, the resamples differ, and the spread brackets them."""
    import json

    from agents.calibrate import bootstrap

    truth = preset("pusht_gym").replace(k_a=1800.0, com_y=-0.004)
    simulated(truth, episodes=12, steps=8).save(tmp_path / "recording.npz")
    summary = bootstrap(tmp_path / "recording.npz", tmp_path, resamples=3, iterations=30, length=5,
                        learning_rate=0.05, progress=False)
    assert json.loads((tmp_path / "bootstrap.json").read_text()) == summary
    k_a = [v["k_a"] for v in summary["values"]]
    assert all(k > 1500.0 for k in k_a) and len(set(k_a)) == 3  # each moved toward 1,800 from the preset's 1,500
    for name, s in summary["spread"].items():
        assert s["min"] <= s["p5"] <= s["p95"] <= s["max"], name
