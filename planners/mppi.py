"""MPPI (model predictive path integral control) on the step: randomized smoothing.

Each iteration samples K control sequences around the nominal one (Gaussian noise
of std ``noise * u_max`` per component and step, the first sample noise-free),
rolls them all out over H steps (``lax.scan`` of the vmapped step, on the model
rho of its choice), and moves the nominal to their softmax-weighted mean,

    w_i = exp(-(J_i - min J) / (temperature * (mean J - min J)))  (normalised),

so ``temperature`` is relative to the spread of the sample costs (dimensionless)
and the update does not depend on the cost's scale (Williams et al. 2017; the
noise-free sample makes it predictive sampling's "keep the best" when the
temperature is small, Howell et al. 2022).  Between control steps the nominal
is shifted by one step (``shift``).  Seeded: the same key gives the same plan.

Two options from iCEM (Pinneri et al., CoRL 2020), on by default: ``noise_beta`` > 0
samples time-correlated ("coloured") perturbations whose power spectrum along the horizon
falls as 1/f^beta (beta 0: white; 2, the default: Brownian-like, smooth pushes), scaled to
the same std; ``keep_elite`` carries each iteration's best sample into the next one's
candidates.  On the 20 first push-T validation tasks (MPC at rho 1e-4) white noise without
the elite solved 18, the defaults 19, at a median 3.2 and 3.7 s of planning per episode
(benchmarks/mppi_variants.py).
"""
from __future__ import annotations

import dataclasses
import time
from functools import lru_cache
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from .controller import Plan, RecedingHorizonController
from .checks import check_int, check_number
from .cost import CostWeights, trajectory_cost
from .ilqr import rollout
from .initial_guess import heuristic_controls
from .options import updated
from .plan import task_goal


@dataclasses.dataclass(frozen=True)
class MPPIOptions(CostWeights):
    """Options of ``MPPIController`` and ``planners.mppi.improve``.

    samples: K sequences per iteration.  horizon: H steps.  noise: std of the sampled
    control perturbation, in units of u_max (0.25: MPC on 8 push-T test tasks, model and
    env at rho = 1e-6, 7/8 where 0.5 gave 1/8; at 1e-4 both 8/8).  temperature: of the
    softmax, relative to the spread of the sample costs (see the module docstring).
    iterations: per control step; first_iterations: of an episode's first plan.
    noise_beta: the perturbations' spectral exponent along the horizon (0: white noise).
    keep_elite: the best sample of an iteration is a candidate of the next.
    model_rho: N m, the rho of the internal rollouts (None: the env's).  smoothing: m,
    the model geometry's smoothing (None: the env's).  seed: of the sampling.  Cost
    weights as in ``CostWeights`` (default: the IPOPT planner's plus a small approach
    term).
    """

    samples: int = 128
    horizon: int = 25
    noise: float = 0.25
    temperature: float = 0.1
    iterations: int = 2
    first_iterations: int = 20
    noise_beta: float = 2.0
    keep_elite: bool = True
    model_rho: Optional[float] = None
    smoothing: Optional[float] = None
    seed: int = 0
    w_approach: float = 1.0  # the cost weights are CostWeights' fields; this default differs

    def __post_init__(self):
        check_int("samples", self.samples, 2)
        check_int("horizon", self.horizon)
        check_int("iterations", self.iterations)
        check_int("first_iterations", self.first_iterations)
        check_int("seed", self.seed, 0)
        check_number("noise", self.noise)
        check_number("temperature", self.temperature)
        check_number("noise_beta", self.noise_beta, strict=False)
        if not isinstance(self.keep_elite, bool):
            raise ValueError(f"MPPI option keep_elite must be True or False, got {self.keep_elite!r}")
        if self.keep_elite and self.samples < 3:
            raise ValueError(f"keep_elite needs samples >= 3 (nominal, elite and one draw), got {self.samples!r}")
        check_number("model_rho", self.model_rho, allow_none=True)
        check_number("smoothing", self.smoothing, strict=False, allow_none=True)
        super().__post_init__()  # the weights

    def replace(self, **changes) -> "MPPIOptions":
        """A copy with some options changed (validated again)."""
        return updated(MPPIOptions, self, "MPPI", **changes)


class Improvement(NamedTuple):
    """controls (H, 2) m: the new nominal; cost: its task cost; costs (iterations, K):
    every sample's cost per iteration (column 0: the nominal the iteration started from)."""

    controls: jax.Array
    cost: jax.Array
    costs: jax.Array


def perturbations(key, shape, beta: float):
    """Standard-normal perturbations (K, H, d) (beta 0), or time-correlated ones with power
    spectrum 1/f^beta along H, scaled to unit std over the batch."""
    if beta == 0:
        return jax.random.normal(key, shape)
    n, horizon, dim = shape
    freqs = jnp.fft.rfftfreq(horizon)
    amplitude = jnp.where(freqs > 0, freqs, freqs[1] if horizon > 1 else 1.0) ** (-beta / 2)
    real, imag = jax.random.normal(key, (2, n, freqs.size, dim))
    series = jnp.fft.irfft(amplitude[None, :, None] * (real + 1j * imag), n=horizon, axis=1)
    return series / jnp.maximum(jnp.std(series, axis=(0, 1), keepdims=True), 1e-12)


def iterate(params, weights, samples: int, iterations: int, beta: float, keep_elite: bool, q0, goal, nominal, key,
            noise, temperature) -> Improvement:
    """``iterations`` MPPI updates with ``samples`` sequences of ``nominal`` (H, 2) m from
    ``q0`` (nq,) toward ``goal`` (3,); ``noise`` in units of u_max; ``beta`` and
    ``keep_elite`` as ``MPPIOptions.noise_beta`` and ``keep_elite``."""
    sigma0 = jnp.zeros(params.n_rows)
    fresh = samples - 2 if keep_elite else samples - 1  # besides the nominal (and the elite)

    def cost_of(us):
        states, _ = rollout(params, q0, us, sigma0)
        return trajectory_cost(params, weights, states, us, goal)

    def one(carry, k):
        us, elite = carry
        eps = noise * params.u_max * perturbations(k, (fresh,) + us.shape, beta)
        kept = [us[None], elite[None]] if keep_elite else [us[None]]
        candidates = jnp.clip(jnp.concatenate(kept + [us[None] + eps]), -params.u_max, params.u_max)
        costs = jax.vmap(cost_of)(candidates)
        costs = jnp.where(jnp.isfinite(costs), costs, jnp.inf)
        best = jnp.min(costs)
        spread = jnp.maximum(jnp.mean(jnp.where(jnp.isfinite(costs), costs, best)) - best, 1e-12)
        w = jax.nn.softmax(-(costs - best) / (temperature * spread))
        return (jnp.tensordot(w, candidates, axes=1), candidates[jnp.argmin(costs)]), costs

    (controls, _), costs = jax.lax.scan(one, (nominal, nominal), jax.random.split(key, iterations))
    return Improvement(controls, cost_of(controls), costs)


def _fixed(weights: CostWeights, samples: int, iterations: int, beta: float, keep_elite: bool):
    """``iterate`` with its static arguments bound: (params, q0, goal, nominal, key, noise, temperature)."""
    return lambda params, *args: iterate(params, weights, samples, iterations, beta, keep_elite, *args)


@lru_cache(maxsize=16)
def compiled(weights: CostWeights, samples: int, iterations: int, beta: float, keep_elite: bool):
    """``iterate`` jitted for one cost, sample count, iteration count and noise colour."""
    return jax.jit(_fixed(weights, samples, iterations, beta, keep_elite))


def improve(params, options: MPPIOptions, q0, goal, nominal, key, iterations: int) -> Improvement:
    """Run ``iterations`` MPPI updates (jitted once per shape): params of the model
    (its rho and smoothing already chosen), q0 (nq,), goal (3,), nominal (H, 2) m."""
    run = compiled(options.weights, options.samples, iterations, float(options.noise_beta), options.keep_elite)
    out = run(params, jnp.asarray(q0, jnp.float64), jnp.asarray(goal, jnp.float64), jnp.asarray(nominal, jnp.float64),
              key, float(options.noise), float(options.temperature))
    return Improvement(np.asarray(out.controls), float(out.cost), np.asarray(out.costs))


@lru_cache(maxsize=16)
def _batched(weights: CostWeights, samples: int, iterations: int, beta: float, keep_elite: bool):
    """``compiled``'s function vmapped over (q0, goal, nominal), one key for the batch."""
    return jax.jit(jax.vmap(_fixed(weights, samples, iterations, beta, keep_elite),
                            in_axes=(None, 0, 0, 0, None, None, None)))


def improve_batch(params, options: MPPIOptions, q0, goals, nominals, key, iterations: int) -> np.ndarray:
    """``improve`` for a batch of starts in one vmapped call, every start with the same
    ``key`` (common random numbers: the same perturbations for every state, so that the
    result is a function of the state): q0 (n, nq), goals (n, 3), nominals (n, H, 2) m ->
    the improved controls (n, H, 2) m."""
    run = _batched(options.weights, options.samples, iterations, float(options.noise_beta), options.keep_elite)
    out = run(params, jnp.asarray(q0, jnp.float64), jnp.asarray(goals, jnp.float64),
              jnp.asarray(nominals, jnp.float64), key, float(options.noise), float(options.temperature))
    return np.asarray(out.controls)


def shift(controls) -> np.ndarray:
    """The warm start for the next control step: drop the first control, hold still at the end."""
    return np.vstack([controls[1:], np.zeros((1, 2))])


def model_params(params, options: MPPIOptions):
    """The env's params with the model rho and smoothing of ``options``."""
    changes = {}
    if options.model_rho is not None:
        changes["rho"] = float(options.model_rho)
    if options.smoothing is not None:
        changes["smoothing"] = float(options.smoothing)
    return params.replace(**changes) if changes else params


class MPPIController(RecedingHorizonController):
    """Receding-horizon MPPI: at every step (``replan_every``, default 1) it runs
    ``options.iterations`` updates (``first_iterations`` for the first plan, started from
    the heuristic push, rounded up to a multiple of ``iterations``) of the nominal
    sequence shifted by the steps taken, on the model
    rho ``options.model_rho`` (default: the env's).  Seeded by ``options.seed``: ``reset``
    restarts the random stream, so an episode replays exactly.  ``options``: an
    ``MPPIOptions`` and/or its fields as keywords."""

    def __init__(self, env, replan_every: int = 1, options: Optional[MPPIOptions] = None, **changes):
        self.options = updated(MPPIOptions, options, "MPPI", **changes)
        self._first_calls = -(-self.options.first_iterations // self.options.iterations)
        super().__init__(env, replan_every)

    def reset(self) -> None:
        super().reset()
        self._key = jax.random.PRNGKey(self.options.seed)

    def _replan(self) -> Plan:
        tic = time.perf_counter()
        base = self.env.unwrapped
        q = base.q
        goal = task_goal(self.env, q)
        if self._plan is None:
            nominal, calls = heuristic_controls(base.params, q, goal, self.options.horizon), self._first_calls
        else:
            nominal, calls = self._plan.controls, 1
            for _ in range(self._index):
                nominal = shift(nominal)
        model = model_params(base.params, self.options)
        for _ in range(calls):  # the first plan: repeated calls of the same compiled iterations
            self._key, key = jax.random.split(self._key)
            out = improve(model, self.options, q, goal, nominal, key, self.options.iterations)
            nominal = out.controls
        return Plan(out.controls / base.params.u_max, out.controls, out.cost, time.perf_counter() - tic)
