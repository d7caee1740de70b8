"""How learnable are a teacher's labels?  Two numbers per teacher, on one fixed set of states
(the reference teacher's own rollouts on ``pusht_gym``):

- **sensitivity**: how far the label moves (median |a(q') - a(q)|, actions in [-1, 1]^2) when
  the whole scene, pusher and block together, is translated by ``shift`` m (1 mm: the goal stays,
  nothing starts to overlap).  A student whose inputs differ by that much can only tell the two
  labels apart at that resolution;
- **fit**: the DAgger student's network and optimiser (``StudentPolicy``, ``train_round``: the
  same settings) trained on 80% of the labelled states; its mean squared error on those and on
  the other 20% (held out).

A label function takes configurations (n, nq) and goals (n, 3) and returns actions (n, 2).
``smoothed(label, m, sigma)`` averages a label over ``m`` translations of the scene drawn from
N(0, sigma^2) per axis (randomised smoothing of the teacher, with common draws for every state).
"""
from __future__ import annotations

import time

import numpy as np
import torch

from planners.expert import translated_scene

from .student_training import DEFAULTS, train_round
from .teacher import rollout_batch
from ..imitation.student_policy import StudentPolicy

SHIFT = 1e-3  # m: the translation of the sensitivity


def teacher_states(teacher, seeds, n: int, every: int = 4, rho: float = 3.4e-5, seed: int = 0) -> tuple:
    """``n`` states (configurations (n, nq), goals (n, 3)) drawn without replacement from every
    ``every``-th step of ``teacher``'s rollouts on ``pusht_gym`` tasks ``seeds`` at ``rho`` (N m)."""
    episodes, _ = rollout_batch(teacher, "pusht_gym", list(seeds), rho, 300)
    qs = np.concatenate([q[:-1:every] for q, _, _, _ in episodes])
    goals = np.concatenate([np.repeat(g[None], len(q[:-1:every]), 0) for q, _, g, _ in episodes])
    if n > len(qs):
        raise ValueError(f"n must be at most the {len(qs)} states of these rollouts, got {n}")
    pick = np.random.default_rng(seed).permutation(len(qs))[:n]
    return qs[pick], goals[pick]


def random_shifts(n: int, size: float, seed: int) -> np.ndarray:
    """``n`` translations (n, 2) of length ``size`` m in uniformly drawn directions."""
    d = np.random.default_rng(seed).normal(size=(n, 2))
    return size * d / np.linalg.norm(d, axis=1, keepdims=True)


def smoothed(label, m: int, sigma: float, seed: int = 1):
    """The label averaged over ``m`` translations of the scene, N(0, ``sigma``^2) m per axis,
    the same ``m`` draws for every call (so that it stays a function of the state)."""
    if m < 1 or sigma < 0:
        raise ValueError(f"smoothing needs m >= 1 and sigma >= 0, got m={m!r}, sigma={sigma!r}")
    draws = np.random.default_rng(seed).normal(size=(m, 2)) * sigma

    def average(q, goals):
        return np.mean([label(translated_scene(q, np.broadcast_to(d, (len(q), 2))), goals) for d in draws], axis=0)

    return average


def sensitivity(label, q, goals, size: float = SHIFT, seed: int = 0) -> tuple:
    """(labels (n, 2) at ``q``, the median and mean |label change| under translations of
    ``size`` m in random directions)."""
    a = np.asarray(label(q, goals), float)
    b = np.asarray(label(translated_scene(q, random_shifts(len(q), size, seed)), goals), float)
    change = np.linalg.norm(a - b, axis=1)
    return a, float(np.median(change)), float(np.mean(change))


def fit(obs, labels, seed: int = 0, updates: int = DEFAULTS["updates"], held_share: float = 0.2) -> tuple:
    """The DAgger state student (``DEFAULTS``' network, batch and rate) trained for ``updates``
    minibatches on the first (1 - ``held_share``) of (obs (n, n_obs), labels (n, 2)); its
    mean squared error on those and on the rest: (train, held out)."""
    obs, labels = np.array(obs, np.float32), np.array(labels, np.float32)  # writable copies for torch
    split = int(round((1 - held_share) * len(obs)))
    torch.manual_seed(seed)
    policy = StudentPolicy("state", obs.shape[1], DEFAULTS["hidden"], DEFAULTS["channels"], DEFAULTS["shift"])
    policy.mean.copy_(torch.from_numpy(obs[:split].mean(0)))
    policy.std.copy_(torch.from_numpy(obs[:split].std(0) + 1e-6))
    optimizer = torch.optim.Adam(policy.parameters(), lr=DEFAULTS["lr"])
    generator = torch.Generator().manual_seed(seed)
    train_round(policy, optimizer, obs[:split], labels[:split], updates, DEFAULTS["batch_size"], generator, False, "fit")
    with torch.no_grad():
        error = ((policy(torch.from_numpy(obs)) - torch.from_numpy(labels)) ** 2).mean(1).numpy()
    return float(error[:split].mean()), float(error[split:].mean())


def label_row(name: str, label, q, goals, observe, seed: int = 0) -> dict:
    """One teacher's row: sensitivity (median, mean), fit (train, held out), the share of
    saturated label components (|a| > 0.99) and the seconds it took."""
    start = time.perf_counter()
    a, median, mean = sensitivity(label, q, goals, seed=seed)
    train, held = fit(observe(q, goals), a, seed)
    return {"teacher": name, "states": len(q), "sensitivity_median": median, "sensitivity_mean": mean,
            "fit_train": train, "fit_held_out": held, "saturated": float(np.mean(np.abs(a) > 0.99)),
            "wall_s": time.perf_counter() - start}
