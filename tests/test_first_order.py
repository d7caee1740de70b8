"""First-order learners (SHAC, APG): the window loss's gradient through the step against
finite differences, reproducibility of one compiled iteration, a real decrease of the loss
on a fixed start, a saved model acting through the controller interface, and argument
checks.  One tiny shape (4 box copies, windows of 4 steps, 8-unit networks) is shared."""
import csv
import functools
import json
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import logpush_env  # noqa: F401  (float64)
from agents.evaluation.evaluate import run_suite, summarize
from agents.evaluation.runs import CHOICE_FILE, EVAL_FILE, EVAL_KEYS, RUN_FILE, choose
from agents.evaluation.suites import standard_suite
from agents.first_order.agent import FirstOrderAgent
from agents.first_order.hyperparams import hyperparams
from agents.first_order.iteration import (Spec, _observe, init_state, iteration, surrogate_step, wall_overshoot,
                                         window_loss)
from agents.first_order.train import train
from agents.models import load_agent
from logpush_env import functional as F
from logpush_env.params import preset

# one xdist worker runs this module (--dist loadgroup): its module fixtures and compiles are made once
pytestmark = pytest.mark.xdist_group("first_order")

BOX = "logpush_env/PushBox-v0"
TINY = dict(n_envs=4, window=4, hidden=(8,), critic_hidden=(8,), critic_iters=1, critic_batches=2, actor_lr=1e-2,
            log_std_init=-2.0)


@pytest.fixture(scope="module")
def spec():
    return Spec.create(preset("box"), "shac", hyperparams(BOX, TINY), 300)


@pytest.fixture(scope="module")
def loss_and_grad():
    return eqx.filter_jit(eqx.filter_value_and_grad(window_loss, has_aux=True))


@functools.partial(jax.jit, static_argnums=1)
def _fixed_envs(params, n_envs):
    """n_envs copies of one box start: pusher left of the box, box off the goal (m); jitted
    whole (params a pytree argument), not op by op at each call."""
    q = jnp.array([-0.15, 0.05, -0.05, 0.08])
    return jax.vmap(lambda _: F.reset_state(params, q, F.default_goal(params)))(jnp.arange(n_envs))


def fixed_start(spec, state):
    """Every copy at the same box start (``_fixed_envs``)."""
    return state._replace(env=_fixed_envs(spec.params, spec.n_envs), elapsed=jnp.zeros(spec.n_envs, jnp.int32))


def test_window_gradient_matches_central_differences(spec, loss_and_grad):
    state = fixed_start(spec, init_state(spec, jnp.asarray(0)))
    rho = jnp.asarray(1e-3)
    noise = jax.random.normal(jax.random.PRNGKey(1), (spec.window, spec.n_envs, 2))
    (_, _), grads = loss_and_grad(state.actor, spec, state, rho, noise)
    params, static = eqx.partition(state.actor, eqx.is_array)
    leaves, treedef = jax.tree.flatten(params)
    leaves = [np.asarray(x) for x in leaves]  # moved in numpy: no eager JAX op to compile per shape
    g = [np.asarray(x) for x in jax.tree.leaves(eqx.filter(grads, eqx.is_array))]
    g_norm = math.sqrt(sum(float(np.sum(x**2)) for x in g))
    assert g_norm > 1e-6  # the gradient is not trivially zero
    eps = 3e-3  # the observation is float32 (the env's): smaller steps see its rounding
    rng = np.random.default_rng(10)
    for _ in range(3):
        direction = [rng.standard_normal(x.shape) for x in leaves]
        norm = math.sqrt(sum(float(np.sum(d**2)) for d in direction))
        direction = [d / norm for d in direction]

        def loss_at(step, direction=direction):
            moved = jax.tree.unflatten(treedef, [jnp.asarray(x + step * d) for x, d in zip(leaves, direction)])
            return float(loss_and_grad(eqx.combine(moved, static), spec, state, rho, noise)[0][0])

        numeric = (loss_at(eps) - loss_at(-eps)) / (2 * eps)
        analytic = sum(float(np.vdot(a, d)) for a, d in zip(g, direction))
        assert numeric == pytest.approx(analytic, rel=1e-2, abs=1e-4 * g_norm)


def leaves_of(tree):
    return [np.asarray(x) for x in jax.tree.leaves(eqx.filter(tree, eqx.is_array))]


def test_one_iteration_is_bit_identical_twice(spec):
    runs = [iteration(spec, init_state(spec, jnp.asarray(3)), jnp.asarray(1e-4)) for _ in range(2)]
    first, second = (leaves_of(r) for r in runs)
    assert len(first) == len(second) > 10
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(first, second))
    other = leaves_of(iteration(spec, init_state(spec, jnp.asarray(4)), jnp.asarray(1e-4)))
    assert not all(np.array_equal(a, b, equal_nan=True) for a, b in zip(first, other))  # the seed matters


def test_iterations_lower_the_loss_on_a_fixed_box_start(spec):
    state = fixed_start(spec, init_state(spec, jnp.asarray(0)))
    key, losses = state.key, []
    for _ in range(30):  # the same start and noise each time: a fixed objective
        state, metrics = iteration(spec, fixed_start(spec, state._replace(key=key)), jnp.asarray(1e-4))
        losses.append(float(metrics["actor_loss"]))
    assert np.all(np.isfinite(losses))
    assert min(losses[-5:]) < losses[0] - 0.1 * abs(losses[0]), losses


def test_a_saved_model_loads_and_acts_through_the_controller_interface(spec, tmp_path):
    out = tmp_path / "run"
    validation = {"validation_threshold": 0.96, "validation_rho": 1e-6, "validation_substeps": 2}
    summary = train("shac", BOX, 2 * spec.n_envs * spec.window, out, overrides={**TINY, **validation},
                    seed=1, eval_freq=16, n_eval_tasks=2, progress=False)
    assert summary["env_steps"] == 2 * spec.n_envs * spec.window and summary["algo"] == "shac"
    assert str(tmp_path) not in (out / RUN_FILE).read_text()
    assert summary["curriculum"]["start"] == 1e-2 and summary["rho"] == preset("box").rho  # the preset's schedule
    rhos = [float(line.split(",")[2]) for line in (out / "progress.csv").read_text().splitlines()[1:]]
    assert rhos[0] == pytest.approx(1e-2) and rhos[1] < rhos[0]
    lines = (out / EVAL_FILE).read_text().splitlines()
    assert lines[0].split(",") == list(EVAL_KEYS) and len(lines) == 3
    agent = load_agent(out)
    assert isinstance(agent, FirstOrderAgent) and agent.batched and agent.env_id == BOX and agent.iterate == "best"
    choice = json.loads((out / "best" / CHOICE_FILE).read_text())
    assert choice["suite"] == "box/validation" and choice["success_threshold"] == 0.96 and choice["index"] == choose(list(csv.DictReader((out / EVAL_FILE).open())))
    assert (choice["rho"], choice["substeps"]) == (1e-6, 2)  # the model validation ran on
    obs = np.random.default_rng(0).uniform(-0.3, 0.3, (3, 4)).astype(np.float32)
    actions = agent.act(obs)
    assert actions.shape == (3, 2) and np.all(np.abs(actions) <= 1)
    best = FirstOrderAgent.load(out / "best")
    # one observation and a batch of one act alike (to rounding: XLA may fuse the two shapes differently)
    np.testing.assert_allclose(best.act(obs[0]), best.act(obs[:1])[0], rtol=1e-12, atol=1e-15)
    rows = run_suite(agent, standard_suite(BOX, "validation", 2), rho=agent.rho)
    assert len(rows) == 2 and summarize(rows)["n_tasks"] == 2
    # the trained actor, not a fresh one, was saved
    fresh = FirstOrderAgent(init_state(spec, jnp.asarray(1)).actor, agent.norm)
    assert not np.allclose(fresh.act(obs), actions)


def test_a_command_past_the_workspace_edge_gets_a_gradient_back_inside(spec):
    """The env clips the pusher's command at the edge, which has no gradient; the actor's
    wall penalty has one, and none inside."""
    p = spec.params
    edge = p.pusher_bound
    q = jnp.array([[edge, 0.0, 0.1, 0.1]])  # pusher on the right edge, box elsewhere
    outward = jnp.array([[0.5, 0.3]])
    # each jitted whole: one compile apiece, not one per operation
    moved = jax.jit(jax.jacobian(lambda a: F.command(p, q[0], a)))(outward[0])  # d u / d action
    assert moved[0, 0] == 0.0 and moved[1, 1] > 0  # clipped along x, free along y
    overshoot = jax.jit(lambda a: wall_overshoot(p, q, a))
    assert np.isclose(float(overshoot(outward)[0]), 0.25)  # (0.5 u_max / u_max)^2
    grad = jax.jit(jax.grad(lambda a: overshoot(a).sum()))(outward)
    assert grad[0, 0] > 0 and grad[0, 1] == 0.0
    assert float(overshoot(-outward)[0]) == 0.0


@pytest.mark.parametrize("kwargs, name", [
    (dict(overrides=dict(window=0)), "window"),
    (dict(n_envs=0), "n_envs"),
    (dict(overrides=dict(n_envs=2.5)), "n_envs"),
    (dict(rho=0.0), "rho"),
    (dict(rho=float("nan")), "rho"),
    (dict(rho=-1e-4, rho_start=1e-3), "rho"),
    (dict(algo="ddpg"), "ddpg"),
    (dict(overrides=dict(bogus=1)), "bogus"),
    (dict(overrides=dict(activation="relu")), "relu"),
    (dict(overrides=dict(wall_penalty=-1.0)), "wall_penalty"),
    (dict(overrides=dict(success_threshold=1.5)), "success_threshold"),
    (dict(overrides=dict(validation_threshold=0.0)), "validation_threshold"),
    (dict(overrides=dict(validation_rho=0.0)), "validation_rho"),
    (dict(overrides=dict(validation_substeps=0)), "validation_substeps"),
    (dict(overrides=dict(forward_rho=-1e-8)), "forward_rho"),
    (dict(overrides=dict(forward_substeps=4)), "forward_substeps needs forward_rho"),
    (dict(overrides=dict(randomise=[("k_a", 1.0, 2.0)])), "randomise"),
    (dict(obs_type="pixels"), "obs_type"),
    (dict(timesteps=0), "timesteps"),
    (dict(env_id="CartPole-v1"), "CartPole-v1"),
])
def test_bad_arguments_raise_value_errors_naming_them(kwargs, name, tmp_path):
    args = dict(algo="shac", env_id=BOX, timesteps=64, out=tmp_path / "never")
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        train(**args)
    assert not (tmp_path / "never").exists()


def test_the_surrogate_step_has_the_hard_models_value_and_the_smooth_models_derivative():
    """Straight-through: past a corner (no contact, by shapely in test_substeps) the near-hard
    model leaves the box where it is, the smoothed one pushes it; the surrogate step's state
    is the first, its Jacobian with respect to the action the second's."""
    smooth = preset("box", rho=1e-4, u_max=0.06)
    forward = dict(rho=1e-8, substeps=4)
    config = F.Config("dense")
    state = F.reset_state(smooth, jnp.array([0.04, 0.083, 0.0, 0.0]), F.default_goal(smooth))
    action = jnp.array([1.0, -1 / 3])  # the sweep past the corner

    def q_next(step, a):
        return step(a)[0].q

    surrogate = jax.jit(lambda a: surrogate_step(smooth, forward, config, state, a))
    hard = jax.jit(lambda a: F.env_step(smooth.replace(**forward), config, state, a))
    soft = jax.jit(lambda a: F.env_step(smooth, config, state, a))
    np.testing.assert_allclose(q_next(surrogate, action), q_next(hard, action), rtol=0, atol=1e-12)
    assert np.linalg.norm(q_next(soft, action)[2:] - state.q[2:]) > 0.003  # the smoothed step pushes
    jac = jax.jacobian(lambda a: q_next(surrogate, a))(action)
    np.testing.assert_allclose(jac, jax.jacobian(lambda a: q_next(soft, a))(action), rtol=1e-9, atol=1e-12)
    out, reference = surrogate(action), hard(action)
    np.testing.assert_allclose(out[1], reference[1], atol=1e-6)  # observation (float32)
    np.testing.assert_allclose(out[2], reference[2], rtol=1e-12)  # reward


K_A_RANGE = (30.0, 300.0)  # the box's nominal k_a is 100 N/m


@pytest.fixture(scope="module")
def randomised():
    return Spec.create(preset("box"), "shac", hyperparams(BOX, {**TINY, "randomise": {"k_a": list(K_A_RANGE)}}), 300)


def test_randomised_copies_step_with_their_own_parameters(randomised, loss_and_grad):
    """Domain randomisation in SHAC's window: each copy's draw of k_a lies in its range, copies
    draw apart, a copy whose episode ends draws anew, and the window of every other copy is the
    rollout of ``env_step`` with its own k_a (its pusher in contact with the box, where k_a
    changes the motion)."""
    spec = randomised
    state = init_state(spec, jnp.asarray(0))
    values = np.asarray(state.copy_values)
    assert values.shape == (spec.n_envs, 1) and np.all((values >= K_A_RANGE[0]) & (values <= K_A_RANGE[1]))
    assert np.ptp(values) > 10.0
    q = jnp.array([-0.10 - spec.params.pusher_radius - 1e-3, 0.08, -0.05, 0.08])  # pusher 1 mm left of the box
    env = jax.vmap(lambda _: F.reset_state(spec.params, q, F.default_goal(spec.params)))(jnp.arange(spec.n_envs))
    elapsed = jnp.array([spec.max_episode_steps - 1, 0, 0, 0], jnp.int32)  # copy 0 truncates after one step
    state = state._replace(env=env, elapsed=elapsed)
    rho = jnp.asarray(1e-3)
    noise = jnp.broadcast_to(jnp.array([12.0, 0.0]), (spec.window, spec.n_envs, 2))  # pushes along +x
    (_, ((end, _, _, after), _)), _ = loss_and_grad(state.actor, spec, state, rho, noise)
    after = np.asarray(after)
    assert after[0, 0] != values[0, 0] and K_A_RANGE[0] <= after[0, 0] <= K_A_RANGE[1]
    np.testing.assert_array_equal(after[1:], values[1:])  # no other episode ended

    @jax.jit
    def rollout(k_a):
        params = spec.params.replace(rho=rho)

        def one(s, eps):  # a scan: the step traced and compiled once, not once per step of the window
            action = state.actor.sample(state.norm(_observe(params, spec.config, s)), eps, spec.stochastic)
            step = jax.vmap(lambda k, x, a: F.env_step(params.replace(k_a=k), spec.config, x, a)[0])
            return step(k_a, s, action), None

        return jax.lax.scan(one, env, noise)[0].q

    own = np.asarray(rollout(jnp.asarray(values[:, 0])))
    nominal = np.asarray(rollout(jnp.full(spec.n_envs, spec.params.k_a)))
    np.testing.assert_allclose(np.asarray(end.q)[1:], own[1:], rtol=0, atol=1e-12)
    assert np.all(np.abs(own[1:, 2] - nominal[1:, 2]) > 1e-5)  # the box moved otherwise with the nominal k_a
    assert np.all(own[1:, 2] > q[2] + 1e-3)  # the push moved the box


@pytest.mark.parametrize("ranges, name", [
    ({"rho": [1e-5, 1e-4]}, "rho"),
    ({"mass": [0.5, 2.0]}, "mass"),
    ({"k_a": [200.0, 100.0]}, "k_a"),
    ({"mu": [0.1, 0.5]}, "mu"),  # the box has no friction
])
@pytest.mark.parametrize("key", ["randomise", "validation_randomise"])
def test_bad_randomisation_ranges_raise_value_errors_naming_them(ranges, name, key, tmp_path):
    with pytest.raises(ValueError, match=name):
        train("shac", BOX, 64, tmp_path / "never", overrides={key: ranges})
    assert not (tmp_path / "never").exists()


def test_cli_randomise_errors_are_one_line(cli_error, tmp_path):
    base = ["train", "--env", BOX, "--timesteps", "64", "--out", str(tmp_path / "never")]
    assert "--randomise goes with" in cli_error([*base, "--algo", "ppo", "--randomise", "k_a=1:2"])
    assert "rho follows the training schedule" in cli_error([*base, "--algo", "shac", "--randomise", "rho=1e-5:1e-4"])
    assert "NAME=LOW:HIGH" in cli_error([*base, "--algo", "shac", "--randomise", "k_a"])
    assert not (tmp_path / "never").exists()


def test_training_success_threshold_reaches_the_training_config():
    """A threshold above 0.95 makes training episodes end (and earn the bonus) only at that coverage."""
    spec = Spec.create(preset("box"), "shac", hyperparams(BOX, {"success_threshold": 0.97}), 300)
    assert spec.config.success_threshold == 0.97


def test_linear_lr_schedule_stops_the_actor_at_its_end(spec):
    """With ``lr_schedule='linear'`` over 2 iterations the third update has step size 0."""
    decayed = spec._replace(actor_decay_steps=2)
    state = init_state(decayed, 0)
    actors = []
    for _ in range(3):
        state, _ = iteration(decayed, state, 1e-3)
        actors.append(jax.tree.leaves(eqx.filter(state.actor, eqx.is_array)))
    assert any(not np.array_equal(a, b) for a, b in zip(actors[0], actors[1]))
    assert all(np.array_equal(a, b) for a, b in zip(actors[1], actors[2]))
