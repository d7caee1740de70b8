"""A tiny math namespace, so that one function is traced by JAX and by CasADi.

The geometry and the step's residual are written against an ``ops`` object
that supplies elementwise scalar functions.  ``JAX_OPS`` builds the simulator;
``casadi_ops()`` builds the planner's symbolic constraints from the same code.
"""
from __future__ import annotations

from types import SimpleNamespace

import jax.numpy as jnp

JAX_OPS = SimpleNamespace(
    sin=jnp.sin,
    cos=jnp.cos,
    atan2=jnp.arctan2,
    exp=jnp.exp,
    log=jnp.log,
    tanh=jnp.tanh,
    sqrt=jnp.sqrt,
    abs=jnp.abs,
    maximum=jnp.maximum,
    minimum=jnp.minimum,
    where=jnp.where,
)


def casadi_ops() -> SimpleNamespace:
    """The same namespace over CasADi symbols (imported lazily: CasADi is optional for the env)."""
    import casadi as ca

    return SimpleNamespace(
        sin=ca.sin,
        cos=ca.cos,
        atan2=ca.atan2,
        exp=ca.exp,
        log=ca.log,
        tanh=ca.tanh,
        sqrt=ca.sqrt,
        abs=ca.fabs,
        maximum=ca.fmax,
        minimum=ca.fmin,
        where=lambda cond, a, b: ca.if_else(cond, a, b),
    )
