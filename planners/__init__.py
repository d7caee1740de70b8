"""Planners for the LogPush envs, sharing one task cost (``planners.cost``) and one
controller interface (``planners.controller``): contact-implicit trajectory
optimization (the paper's method: direct transcription of the env's own step
residual, solved by IPOPT through CasADi with rho continuation, ``planners.plan.plan`` and
``MPCController``), iLQR on the differentiable step (``planners.ilqr``,
``ILQRController``) and MPPI on it (``planners.mppi``, ``MPPIController``)."""
import importlib

# each name's module, imported on first use: ``logpush``'s parser (which reads
# CONTROLLER_NAMES) does not pay for CasADi and the JAX planners
_EXPORTS = {"CONTROLLER_NAMES": "factory", "make_controller": "factory", "ILQRController": "ilqr",
            "ILQROptions": "ilqr", "MPCController": "mpc", "MPPIController": "mppi", "MPPIOptions": "mppi",
            "PlanOptions": "options"}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
