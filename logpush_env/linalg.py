"""Unrolled dense solves for the step's tiny systems (n <= a few).

XLA's general LU solve runs a pivoting loop and library calls per solve, which
cost more than the arithmetic at these sizes; an unrolled Cholesky fuses into a
few elementwise kernels and vectorises across a batch.
"""
import jax.numpy as jnp


def spd_solve(A, b):
    """Solve A x = b for symmetric positive definite A (..., n, n), b (..., n)."""
    n = b.shape[-1]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        L[j][j] = jnp.sqrt(A[..., j, j] - sum(L[j][k] ** 2 for k in range(j)))
        for i in range(j + 1, n):
            L[i][j] = (A[..., i, j] - sum(L[i][k] * L[j][k] for k in range(j))) / L[j][j]
    y = []
    for i in range(n):
        y.append((b[..., i] - sum(L[i][k] * y[k] for k in range(i))) / L[i][i])
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(L[k][i] * x[k] for k in range(i + 1, n))) / L[i][i]
    return jnp.stack(x, axis=-1)
