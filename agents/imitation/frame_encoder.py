"""The diffusion policy's encoder of 96 x 96 frames, trained with the denoiser (as the
paper's ResNet, here ``agents.rl.pixel_encoder``'s small CNN on frames averaged down to
48 x 48, as the pixel RL preset's: half the time per training step of the full frame
here), with random-shift augmentation (Kostrikov et al., DrQ, 2020: pad by ``shift``
pixels, repeating the edge, and crop back at a random offset; the paper's random crop,
without the centre crop it then needs at test time).
"""
from __future__ import annotations

import torch

from ..rl.pixel_encoder import average_pool_weight, conv_encoder, pusher_from_frames
from .frame_augment import FrameAugment


def random_shift(images, shift: int, generator) -> torch.Tensor:
    """Images (N, C, H, W), each moved by its own whole number of pixels in [-shift, shift]
    along both axes (offsets drawn from ``generator``), the border repeated into the gap."""
    n, c, h, w = images.shape
    padded = torch.nn.functional.pad(images, (shift,) * 4, mode="replicate")
    dy, dx = torch.randint(0, 2 * shift + 1, (2, n, 1), generator=generator)
    rows, cols = dy + torch.arange(h), dx + torch.arange(w)  # (N, H), (N, W)
    return padded[torch.arange(n)[:, None, None, None], torch.arange(c)[None, :, None, None],
                  rows[:, None, :, None], cols[:, None, None, :]]


class FrameEncoder(torch.nn.Module):
    """Frames (N, 96, 96, 3) uint8 -> features (N, 2 * channels + 2): the CNN's keypoints of
    the frame averaged over ``downsample`` x ``downsample`` blocks (when a generator is given,
    that image is augmented by ``augment``, a ``FrameAugment`` in its pixels, then shifted by
    ``random_shift``, ``shift`` of its pixels) and the pusher's centre read from the full frame as it came
    (``pusher_from_frames``, frames of ``style``) over the half width ``workspace`` (m)."""

    def __init__(self, workspace: float, channels: int = 16, shift: int = 2, downsample: int = 2,
                 style: str = "pixels", augment: FrameAugment = FrameAugment()):
        super().__init__()
        self.encoder, self.workspace, self.shift = conv_encoder(int(channels)), float(workspace), int(shift)
        self.style, self.augment = style, augment
        self.register_buffer("pool", average_pool_weight(int(downsample)), persistent=False)
        self.features = 2 * int(channels) + 2

    def forward(self, frames, generator=None):
        images = frames.to(torch.float32).permute(0, 3, 1, 2) / 255.0
        images = torch.nn.functional.conv2d(images, self.pool, stride=self.pool.shape[-1])
        if generator is not None and self.augment.active:
            images = self.augment(images, generator)
        if generator is not None and self.shift:
            images = random_shift(images, self.shift, generator)
        pusher = pusher_from_frames(frames, self.workspace, self.style) / self.workspace
        return torch.cat([self.encoder(images), pusher], dim=-1)
