"""``logpush calibrate``: LogPush's push-T model fitted to gym-pusht (system identification).

Records transitions in gym-pusht through the bridge (scripted random pushes, stored
learners' episodes, planner MPC episodes), mapped to LogPush's frame, splits them by
episode into fit and held-out sets, and fits growing sets of parameters
(``PARAMETER_STEPS``) by Adam through the step's gradients (``logpush_env.model_fit``),
each from the ``pusht`` preset.  Windows in which the T comes within ``WALL_MARGIN`` of
gym-pusht's walls are left out: the walls stop the block in gym-pusht, and LogPush's model
has none.  With ``walls`` (``--walls``) the model has gym-pusht's arena walls
(``gym_arena_walls()``) and only the windows in which the T goes more than
``THROUGH_MARGIN`` past a wall's inner face are left out (gym-pusht's walls let a T pushed
hard through; LogPush's hold).  Writes ``calibration.json`` (the recording's make-up, every step's fitted values
and held-out errors after 1 and 10 steps), ``trajectories.png`` (predicted against
gym-pusht block paths on held-out episodes) and ``loss.png``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from logpush_env import model_fit as C
from logpush_env.params import preset

PARAMETER_STEPS = (("k_a",), ("k_a", "mu"), ("k_a", "mu", "inertia"), ("k_a", "mu", "inertia", "rho"),
                   ("k_a", "mu", "inertia", "rho", "com_y"))  # each a fit of its own, from the preset
WALL_MARGIN = 0.01  # m
THROUGH_MARGIN = 5.0 / 600.0  # m (5 px): a model with walls leaves out the states whose T is further past a wall
MOVED = 5e-4  # m: a step in which the block moves more than this is a contact step
TURNED = np.radians(0.5)  # rad: ... and turns more than this, a rotating one


def record_sources(random_episodes: int, agents=(), agent_episodes: int = 20, planner=None,
                   planner_episodes: int = 0, max_steps: int = 60, progress: bool = True) -> dict:
    """Source name -> Recording in gym-pusht: ``random`` (``calibration.RandomPusher``,
    seeds from 10,000), each stored agent of ``agents`` (seeds from 20,000) and the
    ``planner`` MPC (seeds from 30,000), each episode at most ``max_steps`` steps."""
    from logpush_env.gym_pusht import GymPushTEnv

    from .models import load_agent

    env = GymPushTEnv()
    sources = {"random": C.record(env, C.RandomPusher(env, seed=0), range(10_000, 10_000 + random_episodes),
                                  max_steps, progress)}
    for k, path in enumerate(agents):
        first = 20_000 + 1000 * k
        sources[str(path)] = C.record(env, load_agent(path), range(first, first + agent_episodes), max_steps, progress)
    if planner is not None and planner_episodes:
        from planners.factory import make_controller

        sources[planner] = C.record(env, make_controller(planner, env), range(30_000, 30_000 + planner_episodes),
                                    max_steps, progress)
    return sources


def make_up(recording: C.Recording) -> dict:
    """Transitions, contact steps (block moved > MOVED), rotating steps (turned > TURNED)
    and losses of contact (a contact step followed by one without) of a recording."""
    moved = [np.linalg.norm(np.diff(qs[:, 2:4], axis=0), axis=1) > MOVED for qs in recording.qs]
    turned = [np.abs(np.diff(qs[:, 4])) > TURNED for qs in recording.qs]
    return {"episodes": len(recording.qs), "transitions": int(sum(len(a) for a in recording.actions)),
            "contact_steps": int(sum(m.sum() for m in moved)), "rotating_steps": int(sum(t.sum() for t in turned)),
            "contact_losses": int(sum((m[:-1] & ~m[1:]).sum() for m in moved))}


def wall_keep(params):
    """The states a fit of ``params`` keeps (``Recording.windows``' ``keep``): without walls,
    those whose T is more than WALL_MARGIN from gym-pusht's walls; with walls, those whose T
    is not more than THROUGH_MARGIN past one."""
    from logpush_env.gym_pusht import wall_clearance

    if params.walls:
        return lambda q: wall_clearance(q, params.boxes) >= -THROUGH_MARGIN
    return lambda q: wall_clearance(q, params.boxes) > WALL_MARGIN


def merge(recordings) -> C.Recording:
    return C.Recording([q for r in recordings for q in r.qs], [a for r in recordings for a in r.actions])


def calibrate(out="logpush_out/calibrate", random_episodes: int = 200, agents=(), agent_episodes: int = 20,
              planner=None, planner_episodes: int = 0, iterations: int = 300, length: int = 10,
              learning_rate: float = 0.05, seed: int = 0, progress: bool = True, walls: bool = False) -> dict:
    """Record, fit every step of PARAMETER_STEPS and write the files (module docstring)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    sources = record_sources(random_episodes, agents, agent_episodes, planner, planner_episodes, progress=progress)
    record_s = time.perf_counter() - start
    recording = merge(sources.values())
    recording.save(out / "recording.npz")
    fit_set, held_out = recording.split(0.25, seed)
    base = preset("pusht", **_arena(walls))
    keep = wall_keep(base)

    def errors(params):
        return {f"{n}_step": C.prediction_errors(params, held_out, n, keep) for n in (1, length)}

    steps = [{"parameters": [], "values": {}, "held_out": errors(base)}]
    histories = {}
    for names in PARAMETER_STEPS:
        fitted, history = C.fit(base, names, fit_set, length, iterations, learning_rate, seed=seed, keep=keep,
                                progress=progress)
        steps.append({"parameters": list(names), "values": {n: float(getattr(fitted, n)) for n in names},
                      "held_out": errors(fitted)})
        histories[" + ".join(names)] = [loss for _, loss in history]
    best = base.replace(**steps[-1]["values"])
    summary = {"sources": {name: make_up(r) for name, r in sources.items()}, "held_out_share": 0.25,
               "window": length, "iterations": iterations, "learning_rate": learning_rate,
               **({"walls": "gym_arena_walls()", "through_margin_m": THROUGH_MARGIN} if walls else
                  {"wall_margin_m": WALL_MARGIN}),
               "record_s": record_s, "wall_time_s": time.perf_counter() - start, "steps": steps,
               "files": {"trajectories": "trajectories.png", "loss": "loss.png", "recording": "recording.npz"}}
    (out / "calibration.json").write_text(json.dumps(summary, indent=2))
    plot_trajectories(base, best, held_out, out / "trajectories.png", keep)
    plot_losses(histories, out / "loss.png")
    return {"out": str(out), "values": steps[-1]["values"],
            **{f"{k} before -> after (mm)": f"{steps[0]['held_out'][k]['position_mm_mean']:.2f} -> "
                                             f"{steps[-1]['held_out'][k]['position_mm_mean']:.2f}"
               for k in steps[0]["held_out"]}}


def bootstrap(recording_path, out, resamples: int = 8, iterations: int = 100, length: int = 10,
              learning_rate: float = 0.02, seed: int = 0, progress: bool = True, walls: bool = False) -> dict:
    """The spread of the fit: the last step of PARAMETER_STEPS refitted on ``resamples``
    bootstrap resamples of the recording's fit episodes (whole episodes drawn with
    replacement; the same held-out split as ``calibrate``), each from the ``pusht_gym``
    preset's values for ``iterations`` Adam steps.  Writes ``out/bootstrap.json``: each
    resample's values and, per parameter, the min, max, and 5th and 95th percentiles (the
    ranges that domain randomisation draws from).  ``walls``: the model with gym-pusht's
    arena walls, keeping the windows near them (``wall_keep``)."""
    start = time.perf_counter()
    fit_set, _ = C.Recording.load(recording_path).split(0.25, seed)
    names = tuple(n for n in PARAMETER_STEPS[-1] if n != "mu")  # the pusht_gym preset is frictionless
    base = preset("pusht_gym", **_arena(walls))
    keep = wall_keep(base)
    rng = np.random.default_rng(seed)
    values = []
    for k in range(int(resamples)):
        pick = rng.integers(0, len(fit_set.qs), len(fit_set.qs))
        sample = C.Recording([fit_set.qs[i] for i in pick], [fit_set.actions[i] for i in pick])
        fitted, _ = C.fit(base, names, sample, length, iterations, learning_rate, seed=seed + k, keep=keep,
                          progress=progress)
        values.append({n: float(getattr(fitted, n)) for n in names})
    spread = {n: {"min": min(v[n] for v in values), "max": max(v[n] for v in values),
                  "p5": float(np.percentile([v[n] for v in values], 5)),
                  "p95": float(np.percentile([v[n] for v in values], 95)), "preset": float(getattr(base, n))}
              for n in names}
    summary = {"recording": Path(recording_path).name, "resamples": int(resamples), "iterations": iterations,
               "learning_rate": learning_rate, "episodes": len(fit_set.qs), "values": values, "spread": spread,
               "wall_time_s": time.perf_counter() - start}
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "bootstrap.json").write_text(json.dumps(summary, indent=2))
    return summary


def _arena(walls: bool) -> dict:
    from logpush_env.params import gym_arena_walls

    return {"walls": gym_arena_walls()} if walls else {}


def plot_trajectories(before, after, recording: C.Recording, path, keep, episodes: int = 4, steps: int = 40):
    """Block paths of the first ``episodes`` episodes of ``recording`` in which the block moves
    2 cm or more and which ``keep`` keeps throughout their first ``steps`` steps, in gym-pusht
    and as the two models predict them from the same start under the same actions (open loop)."""
    import jax
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .evaluation.figures import save_figure

    chosen = [k for k, qs in enumerate(recording.qs) if len(qs) > steps
              and np.linalg.norm(qs[steps, 2:4] - qs[0, 2:4]) > 0.02 and all(keep(q) for q in qs[: steps + 1])][:episodes]
    fig, axes = plt.subplots(1, len(chosen), figsize=(3.2 * len(chosen), 3.4), squeeze=False)
    for ax, k in zip(axes[0], chosen):
        qs, actions = recording.qs[k][: steps + 1], recording.actions[k][:steps]
        ax.plot(1e3 * qs[:, 2], 1e3 * qs[:, 3], "k-", lw=2, label="gym-pusht")
        for params, style, label in ((before, "C3--", "pusht preset"), (after, "C0-", "calibrated")):
            predicted = np.asarray(jax.jit(C.rollout)(params, qs[0], actions))
            ax.plot(1e3 * predicted[:, 2], 1e3 * predicted[:, 3], style, label=label)
        ax.plot(1e3 * qs[0, 2], 1e3 * qs[0, 3], "ko")
        ax.set(xlabel="block x, mm", ylabel="block y, mm", title=f"held-out episode {k}, {len(actions)} steps")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    return save_figure(fig, path, dpi=110)


def plot_losses(histories: dict, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .evaluation.figures import save_figure

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, losses in histories.items():
        ax.plot(losses, label=name, lw=1)
    ax.set(xlabel="Adam iteration", ylabel="window loss, mm^2 + deg^2 (minibatch)", yscale="log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path, dpi=110)


def _run(args) -> dict:
    if args.bootstrap:
        return bootstrap(args.recording or Path(args.out) / "recording.npz", args.out, args.bootstrap,
                         args.iterations, args.window, seed=args.seed, progress=not args.no_progress,
                         walls=args.walls)
    return calibrate(args.out, args.random_episodes, args.agents, args.agent_episodes, args.planner,
                     args.planner_episodes, args.iterations, args.window, args.learning_rate, args.seed,
                     progress=not args.no_progress, walls=args.walls)


def add_subcommands(subparsers) -> None:
    """Add ``calibrate`` to an argparse subparsers object."""
    cmd = subparsers.add_parser("calibrate", help="fit LogPush's push-T model to gym-pusht transitions (optax, "
                                                  "through the differentiable step)")
    cmd.add_argument("--out", default="logpush_out/calibrate")
    cmd.add_argument("--random-episodes", type=int, default=200, help="episodes of scripted random pushes")
    cmd.add_argument("--agents", nargs="*", default=[], help="stored agents whose gym-pusht episodes are recorded too")
    cmd.add_argument("--agent-episodes", type=int, default=20, help="episodes of each agent")
    cmd.add_argument("--planner", default=None, choices=["ilqr", "mppi", "ipopt"], help="an MPC planner recorded too")
    cmd.add_argument("--planner-episodes", type=int, default=0)
    cmd.add_argument("--iterations", type=int, default=300, help="Adam iterations per fit")
    cmd.add_argument("--window", type=int, default=10, help="steps predicted per window of the loss")
    cmd.add_argument("--learning-rate", type=float, default=0.05)
    cmd.add_argument("--seed", type=int, default=0)
    cmd.add_argument("--bootstrap", type=int, default=0, metavar="N",
                     help="instead of a fit from scratch: the fit's spread over N bootstrap resamples of a stored "
                          "recording's episodes (bootstrap.json)")
    cmd.add_argument("--recording", default=None, help="--bootstrap: the recording.npz (default OUT/recording.npz)")
    cmd.add_argument("--walls", action="store_true",
                     help="the model with gym-pusht's arena walls: windows near the walls are fitted too, only those "
                          "in which gym-pusht lets the T more than 5 px through a wall are left out")
    cmd.add_argument("--no-progress", action="store_true")
    cmd.set_defaults(func=_run)
