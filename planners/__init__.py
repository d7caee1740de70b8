"""Planners for the LogPush envs, sharing one task cost (``planners.cost``) and one
controller interface (``planners.controller``): contact-implicit trajectory
optimization (the paper's method: direct transcription of the env's own step
residual, solved by IPOPT through CasADi with rho continuation, ``plan`` and
``MPCController``), iLQR on the differentiable step (``planners.ilqr``,
``ILQRController``) and MPPI on it (``planners.mppi``, ``MPPIController``)."""
from .factory import CONTROLLER_NAMES, make_controller
from .ilqr import ILQRController, ILQROptions
from .mpc import MPCController
from .mppi import MPPIController, MPPIOptions
from .options import PlanOptions
from .plan import PlanResult, RoundStats, plan

__all__ = [
    "CONTROLLER_NAMES", "ILQRController", "ILQROptions", "MPCController", "MPPIController", "MPPIOptions",
    "PlanOptions", "PlanResult", "RoundStats", "make_controller", "plan",
]
