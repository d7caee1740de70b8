"""Planners for the LogPush envs, sharing one task cost (``planners.cost``) and one
controller interface (``planners.controller``): contact-implicit trajectory
optimization (the paper's method: direct transcription of the env's own step
residual, solved by IPOPT through CasADi with rho continuation, ``plan`` and
``MPCController``), iLQR on the differentiable step (``planners.ilqr``,
``ILQRController``), MPPI on it (``planners.mppi``, ``MPPIController``) and a global
planner, an RRT on the smoothed step tracked by iLQR (``planners.global_rrt``,
``GlobalController``)."""
from .factory import CONTROLLER_NAMES, make_controller
from .global_rrt import GlobalController, GlobalOptions
from .ilqr import ILQRController, ILQROptions
from .mpc import MPCController
from .mppi import MPPIController, MPPIOptions
from .options import PlanOptions
from .plan import PlanResult, RoundStats, plan

__all__ = [
    "CONTROLLER_NAMES", "GlobalController", "GlobalOptions", "ILQRController", "ILQROptions", "MPCController", "MPPIController", "MPPIOptions",
    "PlanOptions", "PlanResult", "RoundStats", "make_controller", "plan",
]
