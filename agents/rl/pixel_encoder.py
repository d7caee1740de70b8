"""Small CNN encoders of the env's frames (96 x 96 x 3 uint8), shared by the pixel
behaviour-cloning policy (``agents.imitation.bc``) and SB3's ``CnnPolicy``
(``PixelFeatures``, the pixel PPO/SAC preset's features extractor).

Both read positions rather than textures: a few convolutions end in a spatial softmax
(Levine et al., JMLR 2016), and the pusher's centre is read from its colour
(``pusher_from_frames``), which costs no parameters and is exact to a fraction of a pixel.
"""
from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


def pusher_contrast(style: str = "pixels") -> tuple:
    """How the pusher stands out in frames of ``style`` (an env obs_type: ``pixels`` or
    ``gym_pixels``): RGB weights of a contrast in which it is the brightest shape, and the
    contrasts (0-255 units) of the brightest other colour of the scene and of the pusher."""
    from logpush_env import style as logpush_style
    from logpush_env.gym_raster import COLORS

    if style == "pixels":  # the red disk: red minus green
        weights = (1.0, -1.0, 0.0)
        others = [255.0 * np.array(logpush_style.rgb(c)) for c in (logpush_style.BACKGROUND_COLOR,
                  logpush_style.BLOCK_COLOR, logpush_style.GOAL_COLOR, logpush_style.EDGE_COLOR)]
        pusher = 255.0 * np.array(logpush_style.rgb(logpush_style.PUSHER_COLOR))
    elif style == "gym_pixels":  # gym-pusht's royal-blue disk: blue minus green
        weights = (0.0, -1.0, 1.0)
        others = [np.array(COLORS[k], float) for k in ("background", "goal", "wall", "block_fill", "block_edge")]
        pusher = np.array(COLORS["agent"], float)
    else:
        raise ValueError(f"unknown frame style {style!r}; choose 'pixels' or 'gym_pixels'")
    return weights, max(float(np.dot(weights, c)) for c in others), float(np.dot(weights, pusher))


def pusher_from_frames(frames, workspace: float, style: str = "pixels") -> torch.Tensor:
    """The pusher's centre (N, 2), m, read from frames (N, H, W, 3) uint8 (a tensor) of
    ``style`` (``pusher_contrast``): the centroid of the pixels weighted by how
    pusher-coloured they are (0 at the brightest other colour, 1 at the pusher's); 0.2 mm
    mean error on the box demonstrations' frames.  ``workspace``: the frame's half width, m
    (1 gives image coordinates in [-1, 1])."""
    weights, low, high = pusher_contrast(style)
    x = frames.to(torch.float32)
    contrast = weights[0] * x[..., 0] + weights[1] * x[..., 1] + weights[2] * x[..., 2]
    weight = torch.clamp((contrast - low) / (high - low), 0.0, 1.0)
    size = frames.shape[-2]
    centres = -workspace + (torch.arange(size, dtype=torch.float32) + 0.5) * (2.0 * workspace / size)
    total = torch.clamp(weight.sum((-1, -2)), min=1e-6)
    px = (weight * centres).sum((-1, -2)) / total  # column j: x = centres[j]
    py = -(weight * centres[:, None]).sum((-1, -2)) / total  # row 0 at y = +workspace
    return torch.stack([px, py], dim=-1)


class SpatialSoftmax(torch.nn.Module):
    """Feature maps (N, C, H, W) -> the expected image position (x, y in [-1, 1]) of each
    channel's softmax (N, 2 C) (Levine et al., JMLR 2016): positions, not textures."""

    def forward(self, maps):
        n, c, h, w = maps.shape
        weights = torch.softmax(maps.reshape(n, c, h * w), dim=-1).reshape(n, c, h, w)
        xs, ys = torch.linspace(-1.0, 1.0, w), torch.linspace(-1.0, 1.0, h)
        return torch.cat([(weights.sum(2) * xs).sum(-1), (weights.sum(3) * ys).sum(-1)], dim=-1)


def average_pool_weight(k: int) -> torch.Tensor:
    """The weight (3, 3, k, k) of a fixed convolution (stride k) that averages each RGB
    channel over k x k blocks: on one CPU thread here 3x faster than avg_pool2d and 4x faster
    than the same as a depthwise (grouped) convolution."""
    return torch.eye(3)[:, :, None, None] * torch.full((k, k), 1.0 / k**2)


def conv_encoder(channels: int) -> torch.nn.Sequential:
    """Images (N, 3, H, W) in [0, 1] -> 2 * ``channels`` keypoints: four 5x5/3x3
    convolutions (two of stride 2, so maps of H/4 x W/4) and a spatial softmax."""
    c = channels
    return torch.nn.Sequential(
        torch.nn.Conv2d(3, c, 5, stride=2, padding=2), torch.nn.ReLU(),
        torch.nn.Conv2d(c, c, 3, stride=2, padding=1), torch.nn.ReLU(),
        torch.nn.Conv2d(c, c, 3, padding=1), torch.nn.ReLU(),
        torch.nn.Conv2d(c, c, 3, padding=1), SpatialSoftmax())


class PixelFeatures(BaseFeaturesExtractor):
    """SB3 features extractor of the env's frames: SB3 hands it (N, 3, H, W) floats in
    [0, 1] (transposed and scaled by the policy).  The frame is average-pooled by
    ``downsample`` (2: to 48 x 48, where ``conv_encoder`` costs a twelfth of the
    multiply-adds of SB3's NatureCNN on 96 x 96).  Features (N, 2 * channels + 2): the
    keypoints of ``conv_encoder`` on the pooled frame, then the pusher's centre in image
    coordinates ([-1, 1]) read from it by ``pusher_from_frames``."""

    def __init__(self, observation_space, channels: int = 16, downsample: int = 2):
        shape = observation_space.shape
        if len(shape) != 3 or shape[0] != 3:
            raise ValueError(f"PixelFeatures needs channel-first RGB frames (3, H, W), got shape {shape}")
        k = int(downsample)
        if k < 1 or shape[1] % k or shape[2] % k:
            raise ValueError(f"downsample must be a positive divisor of the frame size {shape[1:]}, got {downsample!r}")
        super().__init__(observation_space, features_dim=2 * int(channels) + 2)
        self.register_buffer("pool", average_pool_weight(k), persistent=False)
        self.encoder = conv_encoder(int(channels))

    def forward(self, observations):
        pooled = torch.nn.functional.conv2d(observations, self.pool, stride=self.pool.shape[-1])
        pusher = pusher_from_frames((pooled * 255.0).permute(0, 2, 3, 1), 1.0)
        return torch.cat([self.encoder(pooled), pusher], dim=-1)
