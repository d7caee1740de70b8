"""benchmarks/wall_fidelity.py: the window classifier (far, near, touch, through gym-pusht's
walls) on synthetic windows, and the model with gym-pusht's arena walls on held-out windows
that the benchmark recorded in gym-pusht and stored (docs/calibration/walls/windows.npz):
its predicted T never crosses a wall, where gym-pusht's went through, and the refit with
walls (docs/calibration/walls/refit.json) predicts the windows at a wall better than
``pusht_gym`` without walls."""
import importlib.util
import json
import math
from functools import partial
from pathlib import Path

import jax
import numpy as np
import pytest

pytest.importorskip("gym_pusht")

from logpush_env import model_fit as C  # noqa: E402
from logpush_env.gym_frame import SCALE  # noqa: E402
from logpush_env.gym_pusht import wall_clearance  # noqa: E402
from logpush_env.params import gym_arena_walls, preset  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
STORED = REPO / "docs" / "calibration" / "walls"
spec = importlib.util.spec_from_file_location("wall_fidelity", REPO / "benchmarks" / "wall_fidelity.py")
W = importlib.util.module_from_spec(spec)
spec.loader.exec_module(W)

BOXES = preset("pusht_gym").boxes


def t_at_right_wall(gap_px: float, angle: float = 0.0) -> np.ndarray:
    """A q whose T (at ``angle``) has its outline ``gap_px`` px inside gym-pusht's wall x <= x_high
    (negative: past it), the pusher far behind it."""
    from logpush_env.coverage import outline

    c, s = math.cos(angle), math.sin(angle)
    rightmost = max(c * x - s * y for x, y in outline(BOXES))  # of the outline, from the T's origin
    return np.array([0.0, 0.0, W.arena_box()[1] - rightmost - gap_px / SCALE, 0.0, angle])


def window_through(depths_px) -> np.ndarray:
    return np.array([t_at_right_wall(g) for g in depths_px])


def test_clearance_agrees_with_the_bridge():
    rng = np.random.default_rng(0)
    qs = np.column_stack([rng.uniform(-0.3, 0.3, (50, 4)), rng.uniform(-math.pi, math.pi, 50)])
    ours = W.clearance_px(qs, BOXES)
    bridge = np.array([SCALE * wall_clearance(q, BOXES) for q in qs])
    np.testing.assert_allclose(ours, bridge, atol=1e-9)
    assert W.clearance_px(t_at_right_wall(-7.0), BOXES) == pytest.approx(-7.0)


def test_classifier_labels_synthetic_windows():
    length = W.WINDOW
    # the T driven from 30 px inside the right wall to 12 px past it: through
    through = window_through(np.linspace(30.0, -12.0, length + 1))
    assert W.classify(W.clearance_px(through, BOXES)) == "through"
    # pressed 3 px into it (pymunk's soft contact), no further: touch
    pressed = window_through(np.r_[np.linspace(15.0, -3.0, 6), np.full(5, -3.0)])
    assert W.classify(W.clearance_px(pressed, BOXES)) == "touch"
    assert W.classify(W.clearance_px(window_through(np.full(length + 1, 10.0)), BOXES)) == "near"
    assert W.classify(W.clearance_px(window_through(np.full(length + 1, 25.0)), BOXES)) == "far"
    # one state of the window past the threshold is enough
    one = window_through(np.r_[np.full(length, 2.0), -W.THROUGH_PX - 0.5])
    assert W.classify(W.clearance_px(one, BOXES)) == "through"
    # window_labels, on a recording of the through window and its continuation
    recording = C.Recording([np.r_[window_through(np.full(length + 1, 40.0)), through]],
                            [np.zeros((2 * length + 1, 2))])
    labels = W.window_labels(recording, BOXES, length)
    assert len(labels) == len(recording.windows(length)[0])
    assert labels[0] == "far" and labels[-1] == "through"


@pytest.fixture(scope="module")
def stored():
    with np.load(STORED / "windows.npz") as data:
        return {k: data[k] for k in data.files}


@pytest.fixture(scope="module")
def predictions(stored):
    """Predicted states of the stored windows by pusht_gym, with walls, and the refit with walls."""
    values = json.loads((STORED / "refit.json").read_text())["values"]
    models = {"no walls": preset("pusht_gym"), "walls": preset("pusht_gym", walls=gym_arena_walls()),
              "refit": preset("pusht_gym", walls=gym_arena_walls(), **values)}
    walled = jax.jit(jax.vmap(C.rollout, in_axes=(None, 0, 0)))  # one compile for both walled models
    out = {}
    for name, params in models.items():
        run = walled if params.walls else jax.jit(jax.vmap(partial(C.rollout, params)))
        out[name] = np.asarray(run(params, stored["starts"], stored["actions"]) if params.walls
                               else run(stored["starts"], stored["actions"]))
    return out


def test_stored_windows_are_labelled_by_the_classifier(stored):
    for start, after, label in zip(stored["starts"], stored["after"], stored["labels"]):
        assert W.classify(W.clearance_px(np.r_[start[None], after], BOXES)) == label
    assert set(stored["labels"]) == set(W.CLASSES)


def test_walls_hold_where_gym_pusht_lets_the_t_through(stored, predictions):
    start_gap = W.clearance_px(stored["starts"], BOXES)
    recorded = np.minimum(start_gap, W.clearance_px(stored["after"], BOXES).min(axis=1))
    through = stored["labels"] == "through"
    assert (recorded[through] < -W.THROUGH_PX).all()
    for name in ("walls", "refit"):
        predicted = W.clearance_px(predictions[name], BOXES)  # (windows, steps)
        assert np.isfinite(predictions[name]).all()
        # from a start that is not in a wall, no predicted state crosses one by 0.1 mm
        clean = start_gap >= 0.0
        assert clean[through].any()
        assert predicted[clean].min() > -0.06, (name, predicted[clean].min())
        # and however far gym-pusht's T went through, the model's ends the window at the wall or inside
        assert (predicted[:, -1] > -0.06).all(), name
    # the model without walls follows the T through (or further)
    assert W.clearance_px(predictions["no walls"][through], BOXES).min() < -W.THROUGH_PX


def test_refit_with_walls_predicts_the_touch_windows_better(stored, predictions):
    touch = stored["labels"] == "touch"
    error = {name: np.asarray(C.pose_errors(p[touch, -1], stored["after"][touch, -1])[0]).mean()
             for name, p in predictions.items()}
    assert error["refit"] < error["no walls"], error
    assert error["walls"] < error["no walls"], error


def test_calibration_keeps_the_windows_at_the_walls_only_with_walls():
    from agents.calibrate import wall_keep

    touching, pressed, through, away = (t_at_right_wall(g) for g in (0.5, -3.0, -W.THROUGH_PX - 1.0, 20.0))
    with_walls, without = wall_keep(preset("pusht_gym", walls=gym_arena_walls())), wall_keep(preset("pusht_gym"))
    assert [with_walls(q) for q in (touching, pressed, through, away)] == [True, True, False, True]
    assert [without(q) for q in (touching, pressed, through, away)] == [False, False, False, True]
