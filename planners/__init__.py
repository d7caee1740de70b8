"""Contact-implicit trajectory optimization for the LogPush envs (the paper's method):
direct transcription of the env's own step residual, solved by IPOPT through
CasADi with rho continuation, and a receding-horizon controller around it."""
from .mpc import MPCController
from .options import PlanOptions
from .plan import PlanResult, RoundStats, plan

__all__ = ["MPCController", "PlanOptions", "PlanResult", "RoundStats", "plan"]
