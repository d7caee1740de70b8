"""Diffusion Policy's CPU training and acting speed against its levers, measured side by side
in one run on synthetic push-T-shaped data (20 observation numbers, 2 observations, 16-step chunks).

    python benchmarks/dp_training_speed.py [--steps 30] [--repeats 2]

Training levers: torch threads, batch size, U-Net width (down_dims), the EMA of the weights.
Acting lever: DDIM steps (denoising passes per chunk, 50 episodes at once).  Each row reports
samples/s (batch x AdamW steps per second) and its ratio to the first row (the stored models'
settings: 1 thread, batch 64, (32, 64, 128), EMA on); the best of ``repeats`` is kept.
"""
from __future__ import annotations

import argparse
import platform
import time

import torch

from agents.imitation.diffusion import check_settings, network, noise_loss, sample, schedulers

N_OBS = 20  # 9 keypoints and the agent's position, px
SAMPLES = 8192

TRAIN_ROWS = [  # (threads, batch, down_dims, ema)
    (1, 64, (32, 64, 128), True),
    (1, 64, (32, 64, 128), False),
    (2, 64, (32, 64, 128), True),
    (1, 256, (32, 64, 128), True),
    (2, 256, (32, 64, 128), True),
    (1, 256, (64, 128, 256), True),
    (1, 64, (16, 32, 64), True),
]
ACT_STEPS = (10, 5, 3)


def train_rate(threads: int, batch: int, dims, ema_on: bool, steps: int, repeats: int) -> float:
    """Samples per second of AdamW steps (noise loss, backward, step, no learning-rate schedule, EMA if ``ema_on``)."""
    from diffusers.training_utils import EMAModel

    torch.set_num_threads(threads)
    s = check_settings({"down_dims": dims, "batch_size": batch})
    model = network(s, N_OBS)
    ddpm, _ = schedulers(s)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
    ema = EMAModel(model.parameters(), power=0.75, use_ema_warmup=True) if ema_on else None
    generator = torch.Generator().manual_seed(0)
    chunks = torch.rand((SAMPLES, s["horizon"], 2), generator=generator) * 2 - 1
    cond = torch.rand((SAMPLES, s["n_obs_steps"] * N_OBS), generator=generator) * 2 - 1
    valid = torch.ones((SAMPLES, s["horizon"], 1))
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for b in range(steps + 2):
            if b == 2:  # the first two steps warm up
                start = time.perf_counter()
            rows = torch.randint(0, SAMPLES, (batch,), generator=generator)
            loss = noise_loss(model, ddpm, chunks[rows], cond[rows], valid[rows], generator)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if ema is not None:
                ema.step(model.parameters())
        best = max(best, steps * batch / (time.perf_counter() - start))
    return best


def act_rate(inference_steps: int, repeats: int, episodes: int = 50) -> float:
    """Chunks per second sampled by DDIM for ``episodes`` conditions at once, 1 thread."""
    torch.set_num_threads(1)
    s = check_settings({"inference_steps": inference_steps})
    model = network(s, N_OBS).eval()
    _, ddim = schedulers(s)
    cond = torch.zeros((episodes, s["n_obs_steps"] * N_OBS))
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(5):
            sample(model, ddim, cond, s["horizon"], torch.Generator().manual_seed(0))
        best = max(best, 5 * episodes / (time.perf_counter() - start))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30, help="timed AdamW steps per configuration")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    print(f"# {platform.processor() or platform.machine()}, torch {torch.__version__}")
    print("| threads | batch | down_dims | EMA | samples/s | ratio |")
    print("|---:|---:|---|---|---:|---:|")
    base = None
    for threads, batch, dims, ema_on in TRAIN_ROWS:
        r = train_rate(threads, batch, dims, ema_on, args.steps, args.repeats)
        base = base or r
        print(f"| {threads} | {batch} | {dims} | {'on' if ema_on else 'off'} | {r:,.0f} | {r / base:.2f} |", flush=True)
    print("\n| DDIM steps | chunks/s (50 episodes at once) | ratio |")
    print("|---:|---:|---:|")
    first = None
    for k in ACT_STEPS:
        r = act_rate(k, args.repeats)
        first = first or r
        print(f"| {k} | {r:,.0f} | {r / first:.2f} |", flush=True)


if __name__ == "__main__":
    main()
