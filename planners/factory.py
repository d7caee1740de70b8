"""The planners' controllers by name: ``make_controller(name, env, **options)`` gives
``"ipopt"`` (``MPCController``), ``"ilqr"`` (``ILQRController``), ``"mppi"``
(``MPPIController``) or ``"global"`` (``GlobalController``: an RRT on the smoothed step,
tracked by iLQR).  Apart from ``controller`` (the base class they all derive from)
so that no planner module imports its importer."""
from __future__ import annotations

from .global_rrt import GlobalController
from .ilqr import ILQRController
from .mpc import MPCController
from .mppi import MPPIController


def controller_types() -> dict:
    """The controller classes by name."""
    return {"ipopt": MPCController, "ilqr": ILQRController, "mppi": MPPIController, "global": GlobalController}


CONTROLLER_NAMES = ("ipopt", "ilqr", "mppi", "global")


def make_controller(name: str, env, **options):
    """The controller ``name`` (one of ``CONTROLLER_NAMES``) on ``env`` with ``options``
    (its constructor's keywords and its planner's options); bad names or options raise
    ValueErrors naming them."""
    types = controller_types()
    if name not in types:
        raise ValueError(f"unknown controller {name!r}; choose one of {CONTROLLER_NAMES}")
    return types[name](env, **options)
