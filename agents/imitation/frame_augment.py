"""Photometric augmentation of frames for the pixel learners, each kind drawn per image from a
torch generator (deterministic under its seed) and none of them moving the scene, so that the
frame-to-metres map of the labels holds (the random shift, ``frame_encoder.random_shift``, is
the one that moves it):

- ``blur``: a Gaussian blur of standard deviation uniform in [0, blur] pixels (of the image
  the CNN reads: the frame averaged to 48 x 48; the kernel cut at 3 standard deviations of
  the largest);
- ``edge``: edge jitter, each pixel moved by u |grad I|, u uniform in [-edge, edge] per pixel
  and channel, |grad I| the local intensity change per pixel (central differences): the
  antialiased edges change, flat regions do not (what two rasterizers of the same scene
  differ by);
- ``colour``: per image and channel, a gain uniform in [1 - colour, 1 + colour] and an offset
  uniform in [-colour, colour] / 2 (of the full scale);

applied in that order to images (N, C, H, W) with values in [0, 1], then clipped to [0, 1].
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import torch

KINDS = ("blur", "edge", "colour")
LIMITS = {"blur": 2.0, "edge": 1.0, "colour": 0.5}  # the largest setting of each kind


def check_augment(**settings) -> dict:
    """Each kind's strength, checked: a number in [0, LIMITS[kind]]; a ValueError names a bad one."""
    for name, value in settings.items():
        if name not in KINDS:
            raise ValueError(f"unknown frame augmentation {name!r}; choose from {list(KINDS)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= LIMITS[name]:
            raise ValueError(f"{name} must be a number in [0, {LIMITS[name]}], got {value!r}")
    return {name: float(settings.get(name, 0.0)) for name in KINDS}


@dataclass(frozen=True)
class FrameAugment:
    """The three kinds' strengths (module docstring); all 0: the identity."""

    blur: float = 0.0
    edge: float = 0.0
    colour: float = 0.0

    def __post_init__(self):
        check_augment(blur=self.blur, edge=self.edge, colour=self.colour)

    @property
    def active(self) -> bool:
        return bool(self.blur or self.edge or self.colour)

    def __call__(self, images: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """Images (N, C, H, W) in [0, 1] -> augmented images of the same shape, in [0, 1]."""
        if self.blur:
            images = gaussian_blur(images, self.blur * torch.rand(len(images), generator=generator),
                                   math.ceil(3.0 * self.blur))
        if self.edge:
            u = self.edge * (2.0 * torch.rand(images.shape, generator=generator) - 1.0)
            images = images + u * gradient_magnitude(images)
        if self.colour:
            n, c = images.shape[:2]
            gain = 1.0 + self.colour * (2.0 * torch.rand((n, c, 1, 1), generator=generator) - 1.0)
            offset = 0.5 * self.colour * (2.0 * torch.rand((n, c, 1, 1), generator=generator) - 1.0)
            images = images * gain + offset
        return images.clamp(0.0, 1.0)


def gaussian_blur(images: torch.Tensor, sigma: torch.Tensor, radius: int) -> torch.Tensor:
    """Images (N, C, H, W), each blurred by its own standard deviation ``sigma`` (N,) pixels
    (0: unchanged), separably over ``radius`` pixels each side, the border repeated."""
    n, c, h, w = images.shape
    offsets = torch.arange(-radius, radius + 1, dtype=images.dtype)
    s = sigma.to(images.dtype).clamp_min(1e-6)[:, None]
    kernel = torch.exp(-0.5 * (offsets[None] / s) ** 2)
    kernel = (kernel / kernel.sum(1, keepdim=True)).repeat_interleave(c, 0)  # (N * C, 2 radius + 1)
    x = torch.nn.functional.pad(images.reshape(1, n * c, h, w), (radius,) * 4, mode="replicate")
    x = torch.nn.functional.conv2d(x, kernel[:, None, None, :], groups=n * c)
    x = torch.nn.functional.conv2d(x, kernel[:, None, :, None], groups=n * c)
    return x.reshape(n, c, h, w)


def gradient_magnitude(images: torch.Tensor) -> torch.Tensor:
    """|grad I| (N, C, H, W) per pixel by central differences, the border repeated."""
    x = torch.nn.functional.pad(images, (1, 1, 1, 1), mode="replicate")
    dx = 0.5 * (x[..., 1:-1, 2:] - x[..., 1:-1, :-2])
    dy = 0.5 * (x[..., 2:, 1:-1] - x[..., :-2, 1:-1])
    return torch.sqrt(dx * dx + dy * dy)
