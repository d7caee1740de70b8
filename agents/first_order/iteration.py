"""One training iteration of SHAC or APG as one compiled function.

``N`` copies of the functional env are rolled out for ``window`` steps (``lax.scan``) with
autoreset inside (success terminates, ``max_episode_steps`` truncates), and the actor's
loss, the negative mean over copies and steps of

    sum_t gamma^t (r_t - wall_penalty * overshoot_t) + gamma^T V'(s_T)

(V' the target critic, 0 at termination, APG: 0; ``wall_overshoot``; the discount restarts
at each episode end within the window), is differentiated through
the step (the physics' implicit gradients) into the actor.  SHAC then fits the critic to
TD(lambda) targets of the window and soft-updates the target critic.  Everything (rollout,
gradients, Adam steps) is one ``eqx.filter_jit`` call per iteration.

On the hard suite (``Spec.hard_kind``) the model is the kind's world and every task, at
initialisation and at each reset, is one of the compiled PPO's bank of training tasks
(``gymnax_env.hard_bank``, baked into the program as a constant), uniformly by index; the
goal is observed, as the hard env observes it.
"""
from __future__ import annotations

from typing import NamedTuple, Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import optax

from logpush_env import functional as F
from logpush_env.gymnax_env import bank_task, hard_bank
from logpush_env.hard_tasks import kind_params
from logpush_env.params import ModelParams

from .networks import Actor, Critic, Normalizer


class Spec(NamedTuple):
    """The static choices of a run (hashable: one compilation per distinct spec)."""

    params: ModelParams
    config: F.Config
    algo: str
    max_episode_steps: int
    n_envs: int
    window: int
    gamma: float
    lam: float
    actor_lr: float
    critic_lr: float
    betas: tuple
    grad_clip: float
    hidden: tuple
    critic_hidden: tuple
    activation: str
    stochastic: bool
    log_std_init: float
    critic_iters: int
    critic_batches: int
    target_alpha: float
    truncation: Optional[int]
    wall_penalty: float
    actor_decay_steps: Optional[int] = None  # the linear lr schedule's length in actor updates (None: constant)
    randomise: tuple = ()  # domain randomisation: ((parameter, low, high), ...), drawn per copy and episode
    forward_rho: Optional[float] = None  # the rollout's states follow this rho (N m), gradients the schedule's
    forward_substeps: int = 1  # ... and these substeps (``surrogate_step``)
    hard_kind: Optional[str] = None  # the hard task kind (``hard_tasks.KINDS``) trained on, or None
    n_hard_tasks: int = 0  # ... and the size of its bank of training tasks (``gymnax_env.hard_bank``)

    @classmethod
    def create(cls, params: ModelParams, algo: str, hp: dict, max_episode_steps: int,
               iterations: Optional[int] = None) -> "Spec":
        """From checked hyperparameters (``hyperparams.hyperparams``); ``iterations``: the run's
        length, which a ``linear`` lr schedule spans.  With a hard ``kind`` in ``hp``, ``params``
        (the base preset's) get the kind's world and the goal is observed."""
        keys = [k for k in cls._fields
                if k not in ("params", "config", "algo", "max_episode_steps", "actor_decay_steps", "randomise",
                             "forward_rho", "forward_substeps", "hard_kind", "n_hard_tasks")]
        decay = int(iterations) if hp.get("lr_schedule") == "linear" and iterations else None
        kind = hp.get("kind")
        config = F.Config(reward_type=hp["reward_type"], random_goal=kind is not None,
                          success_threshold=float(hp["success_threshold"]))
        randomise = tuple((name, float(low), float(high)) for name, (low, high) in (hp.get("randomise") or {}).items())
        return cls(params=params if kind is None else kind_params(kind, params), config=config, algo=algo,
                   max_episode_steps=int(max_episode_steps), actor_decay_steps=decay, randomise=randomise,
                   forward_rho=hp.get("forward_rho"), forward_substeps=int(hp.get("forward_substeps", 1)),
                   hard_kind=kind, n_hard_tasks=int(hp.get("train_tasks", 0)), **{k: hp[k] for k in keys})

    @property
    def critic(self) -> bool:
        return self.algo == "shac"

    @property
    def bank(self) -> Optional[tuple]:
        """(hard kind, bank size) of the tasks drawn (``new_tasks``), or None: ``F.sample_task``'s."""
        return None if self.hard_kind is None else (self.hard_kind, self.n_hard_tasks)


class TrainState(NamedTuple):
    """Everything that changes between iterations.  env: the copies' states (N, ...);
    task_keys (N, 2): each copy's key for its next task; elapsed (N,): episode steps;
    copy_values (N, len(spec.randomise)): each copy's randomised parameters in this episode."""

    actor: Actor
    critic: Optional[Critic]
    target: Optional[Critic]
    actor_opt: optax.OptState
    critic_opt: Optional[optax.OptState]
    norm: Normalizer
    env: F.State
    task_keys: jax.Array
    elapsed: jax.Array
    key: jax.Array
    copy_values: jax.Array


def n_obs(params: ModelParams, config: F.Config) -> int:
    """Length of the ``state`` observation."""
    state = F.reset_state(params, jnp.zeros(params.nq), jnp.zeros(3))
    return int(F.observe(params, config, state).shape[0])


def optimizer(lr: float, spec: Spec, decay_steps: Optional[int] = None) -> optax.GradientTransformation:
    """Adam after global-norm clipping, its step size falling linearly from ``lr`` to 0 over
    ``decay_steps`` updates when given; non-finite gradients skip the update."""
    rate = lr if decay_steps is None else optax.linear_schedule(lr, 0.0, decay_steps)
    return optax.apply_if_finite(
        optax.chain(optax.clip_by_global_norm(spec.grad_clip), optax.adam(rate, b1=spec.betas[0], b2=spec.betas[1])),
        max_consecutive_errors=2**30)


@eqx.filter_jit  # one compile where it is called outside a compiled iteration (the gradient study)
def new_tasks(params: ModelParams, config: F.Config, keys, bank: Optional[tuple] = None):
    """Fresh episodes for keys (N, 2), split as the env's reset splits them: (next keys, states).
    ``bank`` (``Spec.bank``): each a task of ``hard_bank(*bank)`` (a constant), uniformly by index."""
    split = jax.vmap(jax.random.split)(keys)
    tasks = None if bank is None else tuple(jnp.asarray(a) for a in hard_bank(*bank))

    def one(key):
        q, goal = F.sample_task(params, key, config.random_goal) if bank is None else bank_task(key, *tasks)
        return F.reset_state(params, q, goal)

    return split[:, 0], jax.vmap(one)(split[:, 1])


def draw_values(spec: Spec, keys):
    """Each copy's randomised parameters (N, len(spec.randomise)), uniform in their ranges,
    from the copies' task keys (N, 2) (a key folded apart from the task's own draws)."""
    low = jnp.array([r[1] for r in spec.randomise], jnp.float64)
    high = jnp.array([r[2] for r in spec.randomise], jnp.float64)
    u = jax.vmap(lambda k: jax.random.uniform(jax.random.fold_in(k, 1), low.shape, jnp.float64))(keys)
    return low + (high - low) * u


def copy_params(spec: Spec, params: ModelParams, values) -> ModelParams:
    """``params`` with one copy's randomised parameters ``values`` (len(spec.randomise),)."""
    return params.replace(**{name: values[j] for j, (name, _, _) in enumerate(spec.randomise)})


@eqx.filter_jit
def init_state(spec: Spec, seed: int) -> TrainState:
    """Networks, optimisers, normaliser and the copies' first tasks from ``seed``."""
    k_actor, k_critic, k_env, k_run = jax.random.split(jax.random.PRNGKey(seed), 4)
    size = n_obs(spec.params, spec.config)
    actor = Actor(size, spec.hidden, spec.activation, spec.log_std_init, k_actor)
    critic = Critic(size, spec.critic_hidden, spec.activation, spec.gamma, k_critic) if spec.critic else None
    first_keys = jax.random.split(k_env, spec.n_envs)
    task_keys, env = new_tasks(spec.params, spec.config, first_keys, spec.bank)
    return TrainState(
        actor=actor, critic=critic, target=critic,
        actor_opt=optimizer(spec.actor_lr, spec, spec.actor_decay_steps).init(eqx.filter(actor, eqx.is_array)),
        critic_opt=optimizer(spec.critic_lr, spec).init(eqx.filter(critic, eqx.is_array)) if critic else None,
        norm=Normalizer.create(size), env=env, task_keys=task_keys,
        elapsed=jnp.zeros(spec.n_envs, jnp.int32), key=k_run, copy_values=draw_values(spec, first_keys))


def _observe(params, config, env):
    return jax.vmap(lambda s: F.observe(params, config, s))(env).astype(jnp.float64)


def wall_overshoot(params: ModelParams, q, action):
    """Sum over axes of (commanded pusher position past the workspace edge / u_max)^2 (N,).
    The env clips such commands (``functional.command``), and the clip has zero gradient: a
    policy that drives the pusher into the edge would get none to leave it (box seed 2 did so
    within 20 iterations), so the actor's loss adds this penalty."""
    over = jnp.maximum(jnp.abs(q[:, :2] + action * params.u_max) - params.pusher_bound, 0.0)
    return jnp.sum((over / params.u_max) ** 2, axis=-1)


def surrogate_step(params: ModelParams, forward: dict, config: F.Config, state: F.State, action):
    """``functional.env_step``'s outputs for a step whose value is that of the model
    ``params.replace(**forward)`` (e.g. near-hard: rho 1e-8, 4 substeps) and whose derivative
    is that of ``params`` (the smoothed step), at the same state (straight-through): the
    rollout meets no force at a distance and no contact through a tangent, and the actor's
    gradient is the smoothed model's.  info: ``is_success`` only."""
    hard = params.replace(**forward)
    u = F.command(params, state.q, jnp.asarray(action, jnp.float64))
    same_gaps = 0.5 * jnp.log(hard.rho / params.rho)  # sigma of the hard solve -> the smooth one's, gaps kept
    q_smooth = F.substepped(params, state.q, u, state.sigma + same_gaps)[0]
    q_hard, sigma = F.substepped(hard, state.q, u, state.sigma)[:2]
    nxt = F.State(q=q_smooth + jax.lax.stop_gradient(q_hard - q_smooth), sigma=sigma, goal=state.goal)
    metrics = F.task_metrics(params, config, nxt)
    return (nxt, F.observe(params, config, nxt), F.reward(params, config, state, nxt, metrics), metrics[3],
            {"is_success": metrics[3]})


def window_loss(actor: Actor, spec: Spec, state: TrainState, rho, noise):
    """The actor's loss over one window from ``state`` at barrier weight ``rho`` (N m), with
    exploration noise (window, N, 2); aux: (env, task_keys, elapsed, copy_values) at the
    window's end and the per-step records (obs, reward, done, terminated, success, next value).
    Each copy steps with its own randomised parameters (``spec.randomise``), drawn anew with
    each task; everything else reads the nominal ``params``.  With ``spec.forward_rho`` the
    steps are ``surrogate_step``s."""
    params = spec.params.replace(rho=rho)
    cfg, norm, target = spec.config, state.norm, state.target
    if spec.forward_rho is None:
        step_env = jax.vmap(lambda values, s, a: F.env_step(copy_params(spec, params, values), cfg, s, a))
    else:
        forward = dict(rho=spec.forward_rho, substeps=spec.forward_substeps)
        step_env = jax.vmap(lambda values, s, a: surrogate_step(copy_params(spec, params, values), forward, cfg, s, a))

    def value(obs):
        return target(norm(obs)) if spec.critic else jnp.zeros(obs.shape[0])

    def body(carry, inputs):
        env, task_keys, elapsed, values, disc, total = carry
        t, eps = inputs
        obs = _observe(params, cfg, env)
        action = actor.sample(norm(obs), eps, spec.stochastic)
        nxt, obs_next, reward, terminated, info = step_env(values, env, action)
        reward_for_actor = reward - spec.wall_penalty * wall_overshoot(params, env.q, action)
        elapsed = elapsed + 1
        done = terminated | (elapsed >= spec.max_episode_steps)
        v_next = jnp.where(terminated, 0.0, value(obs_next.astype(jnp.float64)))
        last = t == spec.window - 1
        total = total + disc * reward_for_actor + jnp.where(done | last, disc * spec.gamma * v_next, 0.0)
        disc = jnp.where(done, 1.0, disc * spec.gamma)
        next_keys, fresh = new_tasks(params, cfg, task_keys, spec.bank)
        env = jax.tree.map(lambda a, b: jnp.where(done.reshape((-1,) + (1,) * (a.ndim - 1)), a, b), fresh, nxt)
        if spec.randomise:  # static: a run without randomisation draws nothing
            values = jnp.where(done[:, None], draw_values(spec, task_keys), values)
        task_keys = jnp.where(done[:, None], next_keys, task_keys)
        elapsed = jnp.where(done, 0, elapsed)
        if spec.truncation is not None:
            cut = (t + 1) % spec.truncation == 0
            env = jax.tree.map(lambda a: jnp.where(cut, jax.lax.stop_gradient(a), a), env)
        record = (obs, reward, done, terminated, info["is_success"], jax.lax.stop_gradient(v_next))
        return (env, task_keys, elapsed, values, disc, total), jax.lax.stop_gradient(record)

    n = spec.n_envs
    init = (state.env, state.task_keys, state.elapsed, state.copy_values, jnp.ones(n), jnp.zeros(n))
    (env, task_keys, elapsed, values, _, total), records = jax.lax.scan(body, init, (jnp.arange(spec.window), noise))
    return -jnp.sum(total) / (spec.window * n), ((env, task_keys, elapsed, values), records)


def td_lambda(spec: Spec, reward, done, v_next):
    """TD(lambda) targets (window, N): G_t = r_t + gamma ((1 - lam) V'_{t+1} + lam G_{t+1}),
    G_{t+1} replaced by V'_{t+1} at episode ends and at the window's end."""

    def body(g_next, inputs):
        r, d, v = inputs
        g = r + spec.gamma * jnp.where(d, v, (1 - spec.lam) * v + spec.lam * g_next)
        return g, g

    _, targets = jax.lax.scan(body, v_next[-1], (reward, done, v_next), reverse=True)
    return targets


def _fit_critic(spec: Spec, critic, opt_state, norm, obs, targets, key):
    """``critic_iters`` epochs of ``critic_batches`` Adam steps on the squared TD error:
    (critic, optimiser state, mean loss of the last epoch)."""
    x, y = norm(obs.reshape(-1, obs.shape[-1])), targets.reshape(-1)
    opt = optimizer(spec.critic_lr, spec)

    def loss(model, xb, yb):
        return jnp.mean((model(xb) - yb) ** 2)

    def minibatch(carry, idx):
        model, opt_state = carry
        value, grads = eqx.filter_value_and_grad(loss)(model, x[idx], y[idx])
        updates, opt_state = opt.update(grads, opt_state, eqx.filter(model, eqx.is_array))
        return (eqx.apply_updates(model, updates), opt_state), value

    def epoch(carry, k):
        order = jax.random.permutation(k, x.shape[0]).reshape(spec.critic_batches, -1)
        return jax.lax.scan(minibatch, carry, order)

    (critic, opt_state), losses = jax.lax.scan(epoch, (critic, opt_state), jax.random.split(key, spec.critic_iters))
    return critic, opt_state, jnp.mean(losses[-1])


def _soft_update(alpha: float, target, critic):
    """alpha * target + (1 - alpha) * critic, leaf by leaf."""
    return jax.tree.map(lambda t, c: alpha * t + (1 - alpha) * c, target, critic)


@eqx.filter_jit
def iteration(spec: Spec, state: TrainState, rho):
    """One iteration at training barrier weight ``rho`` (N m): (new state, metrics dict)."""
    key, k_noise, k_critic = jax.random.split(state.key, 3)
    noise = jax.random.normal(k_noise, (spec.window, spec.n_envs, 2))
    (loss, ((env, task_keys, elapsed, values), records)), grads = eqx.filter_value_and_grad(window_loss, has_aux=True)(
        state.actor, spec, state, rho, noise)
    obs, reward, done, terminated, success, v_next = records
    updates, actor_opt = optimizer(spec.actor_lr, spec, spec.actor_decay_steps).update(grads, state.actor_opt,
                                                              eqx.filter(state.actor, eqx.is_array))
    actor = eqx.apply_updates(state.actor, updates)
    critic, target, critic_opt, critic_loss = state.critic, state.target, state.critic_opt, jnp.nan
    if spec.critic:
        targets = td_lambda(spec, reward, done, v_next)
        critic, critic_opt, critic_loss = _fit_critic(spec, critic, critic_opt, state.norm, obs, targets, k_critic)
        target = _soft_update(spec.target_alpha, target, critic)
    metrics = dict(actor_loss=loss, grad_norm=optax.tree.norm(grads), critic_loss=critic_loss,
                   reward_mean=jnp.mean(reward), episodes=jnp.sum(done), successes=jnp.sum(terminated & success))
    new = TrainState(actor=actor, critic=critic, target=target, actor_opt=actor_opt, critic_opt=critic_opt,
                     norm=state.norm.update(obs), env=env, task_keys=task_keys, elapsed=elapsed, key=key,
                     copy_values=values)
    return new, metrics
