"""The pixel policies' encoder: SB3's features extractor reads the env's frames as SB3 hands
them over (channel-first, scaled to [0, 1]), pools them exactly, and finds the pusher."""
import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.rl.pixel_encoder import PixelFeatures

BOX = "logpush_env/PushBox-v0"


def channel_first(frames) -> torch.Tensor:
    """What SB3's CnnPolicy does to uint8 frames (N, H, W, 3): transpose, scale to [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).to(torch.float32) / 255.0


@pytest.fixture(scope="module")
def frames_and_pushers():
    env = gym.make(BOX, obs_type="pixels").unwrapped
    rng = np.random.default_rng(3)
    frames, pushers = [], []
    for seed in range(12):
        frame, _ = env.reset(seed=seed)
        for _ in range(int(rng.integers(0, 20))):
            frame, *_ = env.step(rng.uniform(-1, 1, 2))
        frames.append(frame)
        pushers.append(env.q[:2] / env.params.workspace)
    return np.stack(frames), np.stack(pushers)


def test_features_find_the_pusher_within_a_fraction_of_a_pooled_pixel(frames_and_pushers):
    frames, pushers = frames_and_pushers
    extractor = PixelFeatures(gym.spaces.Box(0.0, 1.0, (3, 96, 96), np.float32))
    with torch.no_grad():
        features = extractor(channel_first(frames)).numpy()
    assert features.shape == (len(frames), extractor.features_dim) and np.all(np.isfinite(features))
    pooled_pixel = 2.0 / 48  # image coordinates span [-1, 1] over 48 pooled pixels
    assert np.max(np.abs(features[:, -2:] - pushers)) < 0.25 * pooled_pixel
    keypoints = features[:, :-2]
    assert np.all(np.abs(keypoints) <= 1.0)


def test_pooling_is_the_average_over_blocks(frames_and_pushers):
    x = channel_first(frames_and_pushers[0])
    for k in (1, 2, 4):
        extractor = PixelFeatures(gym.spaces.Box(0.0, 1.0, (3, 96, 96), np.float32), downsample=k)
        pooled = torch.nn.functional.conv2d(x, extractor.pool, stride=k)
        torch.testing.assert_close(pooled, torch.nn.functional.avg_pool2d(x, k), rtol=0, atol=1e-6)


@pytest.mark.parametrize("shape, kwargs, match", [((96, 96, 3), {}, r"\(96, 96, 3\)"),
                                                  ((3, 96, 96), dict(downsample=5), "downsample.*5"),
                                                  ((3, 96, 96), dict(downsample=0), "downsample.*0")])
def test_bad_frames_or_pooling_are_refused(shape, kwargs, match):
    with pytest.raises(ValueError, match=match):
        PixelFeatures(gym.spaces.Box(0.0, 1.0, shape, np.float32), **kwargs)
