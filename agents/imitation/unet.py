"""Diffusion Policy's conditional 1D temporal U-Net (Chi et al., RSS 2023, their
``ConditionalUnet1D`` with global conditioning), in torch.

It maps a noisy action sequence (N, horizon, action_dim), the diffusion step (N,) and a
condition vector (N, cond_dim) (the flattened observation history) to the predicted noise
(N, horizon, action_dim).  The sequence is convolved along time; every residual block is
FiLM-conditioned (Perez et al., AAAI 2018): a per-channel scale and bias computed from the
step embedding and the condition.  Each level but the last halves the time axis, so
``horizon`` must be divisible by 2 ** (len(down_dims) - 1).
"""
from __future__ import annotations

import math

import torch
from torch import nn


class SinusoidalEmbedding(nn.Module):
    """Diffusion steps (N,) -> sinusoidal embeddings (N, dim) (Vaswani et al., 2017)."""

    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim

    def forward(self, t):
        half = self.dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / (half - 1))
        angles = t.to(torch.float32)[:, None] * freqs[None]
        return torch.cat([angles.sin(), angles.cos()], dim=-1)


def conv_block(c_in: int, c_out: int, kernel: int, groups: int) -> nn.Sequential:
    """Conv1d (same length) -> GroupNorm -> Mish, on (N, c_in, T)."""
    return nn.Sequential(nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2), nn.GroupNorm(groups, c_out), nn.Mish())


class FiLMResidualBlock(nn.Module):
    """Two conv blocks (N, c_in, T) -> (N, c_out, T), the first one's output scaled and
    shifted per channel by a linear map of the condition (N, cond_dim); a 1x1 convolution
    on the skip path where the widths differ."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel: int, groups: int):
        super().__init__()
        self.first, self.second = conv_block(c_in, c_out, kernel, groups), conv_block(c_out, c_out, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x, cond):
        scale, bias = self.film(cond)[..., None].chunk(2, dim=1)
        return self.second(scale * self.first(x) + bias) + self.skip(x)


class ConditionalUnet1D(nn.Module):
    """The denoiser: (sample (N, T, action_dim), step (N,) or scalar, cond (N, cond_dim))
    -> predicted noise (N, T, action_dim).  ``down_dims``: the channels of each level (the
    paper's 256-512-1024; 64-128-256 here by default, 1/16 of the multiply-adds, for a CPU);
    ``step_dim``: the width of the diffusion-step embedding."""

    def __init__(self, action_dim: int, cond_dim: int, down_dims=(64, 128, 256), kernel: int = 5, groups: int = 8,
                 step_dim: int = 128):
        super().__init__()
        self.step_encoder = nn.Sequential(SinusoidalEmbedding(step_dim), nn.Linear(step_dim, 4 * step_dim), nn.Mish(),
                                          nn.Linear(4 * step_dim, step_dim))
        film_dim = step_dim + cond_dim
        dims = [action_dim, *down_dims]
        levels = list(zip(dims[:-1], dims[1:]))

        def block(c_in, c_out):
            return FiLMResidualBlock(c_in, c_out, film_dim, kernel, groups)

        self.down = nn.ModuleList(
            nn.ModuleList([block(c_in, c_out), block(c_out, c_out),
                           nn.Conv1d(c_out, c_out, 3, stride=2, padding=1) if i < len(levels) - 1 else nn.Identity()])
            for i, (c_in, c_out) in enumerate(levels))
        self.mid = nn.ModuleList([block(dims[-1], dims[-1]), block(dims[-1], dims[-1])])
        self.up = nn.ModuleList(
            nn.ModuleList([block(2 * c_out, c_in), block(c_in, c_in), nn.ConvTranspose1d(c_in, c_in, 4, stride=2, padding=1)])
            for c_in, c_out in reversed(levels[1:]))
        self.final = nn.Sequential(conv_block(down_dims[0], down_dims[0], kernel, groups),
                                   nn.Conv1d(down_dims[0], action_dim, 1))

    def forward(self, sample, step, cond):
        x = sample.transpose(1, 2)  # (N, action_dim, T)
        step = torch.as_tensor(step).reshape(-1).expand(len(x))
        film = torch.cat([self.step_encoder(step), cond], dim=-1)
        skips = []
        for first, second, downsample in self.down:
            x = second(first(x, film), film)
            skips.append(x)
            x = downsample(x)
        for mid in self.mid:
            x = mid(x, film)
        for first, second, upsample in self.up:
            x = upsample(second(first(torch.cat([x, skips.pop()], dim=1), film), film))
        return self.final(x).transpose(1, 2)
