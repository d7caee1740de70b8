"""The force felt by the pusher around the block, for several rho (the paper's Figs. 1-2)."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .dynamics import problem_data, step
from .params import ModelParams


def force_field(params: ModelParams, n: int = 81, extent: float = 0.2):
    """Contact force on a pusher held still (u = 0) at each point of an n x n grid of
    half-width ``extent`` m around the block at the origin (its rest angle).

    Returns X, Y (n, n) m, and the force on the pusher Fx, Fy (n, n) N; NaN where
    the pusher centre lies inside the block."""
    xs = np.linspace(-extent, extent, n)
    X, Y = np.meshgrid(xs, xs)
    tail = [0.0, 0.0] + ([0.0] if params.rotation else [])
    q = np.array([[x, y, *tail] for x, y in zip(X.ravel(), Y.ravel())])

    def pusher_force(q):
        result = step(params, q, jnp.zeros(2))
        _, _, phi, J = problem_data(params, q, jnp.zeros(2))
        return J[:, :2].T @ result.lam, jnp.min(phi)

    force, gap = jax.jit(jax.vmap(pusher_force))(q)
    force = np.where((np.asarray(gap) > -params.pusher_radius)[:, None], np.asarray(force), np.nan)
    return X, Y, force[:, 0].reshape(n, n), force[:, 1].reshape(n, n)


def plot_force_fields(base: ModelParams, rhos, path, n: int = 81, extent: float = 0.2) -> dict:
    """Side-by-side panels of |F| (log colour) and its direction (arrows) for each rho; writes ``path`` (PNG).
    Returns, per rho, the force magnitude at a few distances straight out from the block."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    from .rendering import block_polygon

    rhos = sorted(rhos, reverse=True)
    fig, axes = plt.subplots(1, len(rhos), figsize=(4 * len(rhos), 4.2), squeeze=False)
    profile = {}
    for ax, rho in zip(axes[0], rhos):
        params = base.replace(rho=float(rho))
        X, Y, Fx, Fy = force_field(params, n, extent)
        magnitude = np.hypot(Fx, Fy)
        image = ax.pcolormesh(X, Y, magnitude, norm=LogNorm(1e-5, 1e1), cmap="viridis", shading="auto")
        skip = max(1, n // 16)
        unit = np.where(magnitude > 0, 1.0 / np.where(magnitude > 0, magnitude, 1.0), 0.0)
        sl = (slice(None, None, skip), slice(None, None, skip))
        ax.quiver(X[sl], Y[sl], (Fx * unit)[sl], (Fy * unit)[sl], color="w", alpha=0.7, scale=30, width=0.004)
        pose = (0.0, 0.0, 0.0 if params.rotation else params.fixed_angle)
        ax.fill(*block_polygon(params.boxes, pose).T, fc="#dddddd", ec="k")
        ax.set_title(f"rho = {rho:g} N m")
        ax.set_aspect("equal")
        row = n // 2
        profile[float(rho)] = {f"{x:.3f}": float(m) for x, m in zip(X[row], magnitude[row]) if x > 0 and np.isfinite(m)}
    fig.colorbar(image, ax=axes[0].tolist(), label="|force on pusher| (N)", shrink=0.8)
    fig.suptitle(f"{base.name}: force felt by a pusher held still")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return profile
