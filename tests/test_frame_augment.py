"""The pixel learners' frame augmentation: deterministic under its generator's seed, within its
stated ranges, and the identity where it says so (flat regions under edge jitter, everything
at strength 0 and in evaluation)."""
import numpy as np
import pytest
import torch

from agents.imitation.frame_augment import FrameAugment, check_augment, gaussian_blur, gradient_magnitude
from agents.imitation.student_policy import StudentPolicy


def scene(n: int = 4, seed: int = 0) -> torch.Tensor:
    """Images (n, 3, 32, 32) in [0, 1]: a flat background with a brighter square at a random place."""
    rng = np.random.default_rng(seed)
    images = np.full((n, 3, 32, 32), 0.2)
    for k in range(n):
        i, j = rng.integers(4, 16, 2)
        images[k, :, i : i + 12, j : j + 12] = rng.uniform(0.5, 0.9, (3, 1, 1))
    return torch.tensor(images, dtype=torch.float32)


@pytest.mark.parametrize("kind, strength", [("blur", 1.5), ("edge", 0.4), ("colour", 0.3)])
def test_each_kind_is_deterministic_under_the_seed_and_stays_in_range(kind, strength):
    images = scene()
    augment = FrameAugment(**{kind: strength})
    a = augment(images, torch.Generator().manual_seed(3))
    b = augment(images, torch.Generator().manual_seed(3))
    c = augment(images, torch.Generator().manual_seed(4))
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert a.shape == images.shape and float(a.min()) >= 0.0 and float(a.max()) <= 1.0
    assert not torch.equal(a, images)


def test_strength_zero_and_evaluation_leave_frames_as_they_are():
    images = scene()
    assert torch.equal(FrameAugment()(images, torch.Generator().manual_seed(0)), images)
    torch.manual_seed(0)
    plain = StudentPolicy("gym_pixels", 6, (16,), 4, 0)
    torch.manual_seed(0)
    augmented = StudentPolicy("gym_pixels", 6, (16,), 4, 0, FrameAugment(blur=1.0, edge=0.5, colour=0.3))
    frames = torch.from_numpy(np.random.default_rng(0).integers(0, 256, (3, 96, 96, 3), dtype=np.uint8))
    with torch.no_grad():
        assert torch.equal(plain(frames), augmented(frames))  # no generator: no augmentation
        trained = augmented(frames, torch.Generator().manual_seed(0))
    assert not torch.equal(trained, plain(frames))


def test_blur_keeps_the_light_and_spreads_a_point_by_its_standard_deviation():
    point = torch.zeros(3, 1, 41, 41)
    point[:, :, 20, 20] = 1.0
    sigma = torch.tensor([0.0, 0.8, 1.7])
    blurred = gaussian_blur(point, sigma, radius=6)
    assert torch.equal(blurred[0], point[0])
    offsets = torch.arange(41.0) - 20.0
    for k in (1, 2):
        image = blurred[k, 0]
        assert float(image.sum()) == pytest.approx(1.0, abs=1e-5)
        variance_x = float((image.sum(0) * offsets**2).sum())
        variance_y = float((image.sum(1) * offsets**2).sum())
        # the sampled Gaussian's variance, cut at 6 pixels: within 3 % of sigma^2 at these sigmas
        assert variance_x == pytest.approx(float(sigma[k]) ** 2, rel=0.03)
        assert variance_y == pytest.approx(variance_x, rel=1e-5)


def test_edge_jitter_moves_only_edges_and_by_at_most_its_bound():
    images = scene()
    out = FrameAugment(edge=0.5)(images, torch.Generator().manual_seed(0))
    grad = gradient_magnitude(images)
    flat = grad == 0
    assert flat.float().mean() > 0.5 and torch.equal(out[flat], images[flat])
    assert bool(torch.all((out - images).abs() <= 0.5 * grad + 1e-7))
    assert float((out - images).abs().max()) > 0.0


def test_colour_noise_is_one_gain_and_offset_per_image_and_channel_within_range():
    images = scene(6)
    strength = 0.3
    out = FrameAugment(colour=strength)(images, torch.Generator().manual_seed(1))
    for k in range(len(images)):
        for ch in range(3):
            x, y = images[k, ch].flatten().numpy(), out[k, ch].flatten().numpy()
            inside = (y > 0.0) & (y < 1.0)
            gain, offset = np.polyfit(x[inside], y[inside], 1)
            assert 1.0 - strength - 1e-4 <= gain <= 1.0 + strength + 1e-4
            assert abs(offset) <= strength / 2 + 1e-4
            np.testing.assert_allclose(y[inside], gain * x[inside] + offset, atol=1e-5)


@pytest.mark.parametrize("settings, message", [
    ({"shift": 1.0}, "unknown frame augmentation 'shift'"),
    ({"blur": -0.1}, r"blur must be a number in \[0, 2.0\], got -0.1"),
    ({"edge": 1.5}, r"edge must be a number in \[0, 1.0\], got 1.5"),
    ({"colour": float("nan")}, r"colour must be a number in \[0, 0.5\], got nan"),
    ({"blur": True}, "blur must be a number"),
])
def test_bad_settings_are_refused_by_name(settings, message):
    with pytest.raises(ValueError, match=message):
        check_augment(**settings)


def test_a_state_student_refuses_frame_augmentation(tmp_path):
    from agents.teaching.student_training import train_student

    with pytest.raises(ValueError, match=r"augment frames; obs_type 'state' has none"):
        train_student("models/pusht_shac/seed_0", tmp_path, progress=False, blur=1.0)
