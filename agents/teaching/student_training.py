"""Training DAgger students of a stored teacher (Ross, Gordon, Bagnell, AISTATS 2011) on the state or
on 96 x 96 frames: ``logpush train --algo dagger --expert models/pusht_shac/seed_0
[--obs-type pixels|gym_pixels] --out models/student_pusht_pixels``.

The teacher is any stored agent that acts on batches of state observations (SHAC, APG;
``agents.models.load_agent``); the student reads the env's observation of ``obs_type``
(``state``, LogPush's ``pixels`` or gym-pusht-style ``gym_pixels``).  Round r rolls out
``episodes`` tasks of the teacher's ``demos`` split in lockstep in the batched env at the
teacher's rho; at every step each episode executes the teacher's action with probability
``beta_r = beta * decay**r`` (Ross et al.'s mixture; round 0 with the default beta 1 is the
teacher's own rollouts), else the student's.  The teacher labels every visited state (its
deterministic action on the env's privileged ``state_obs``), the samples join the
aggregate, and the student trains on the whole aggregate for ``updates`` minibatches
(Adam, warm start; frames random-shifted by ``shift`` pooled pixels, as DrQ, and augmented
by ``blur``, ``edge`` and ``colour``: ``agents.imitation.frame_augment``).  After the last
round, ``polish`` more minibatches on the aggregate with the learning rate falling linearly
to 0 (at a constant rate the last round's student is one noisy snapshot of many).
With the iLQR teacher and ``--planner-option guide_weight=W`` (> 0) the teacher is policy-guided
from round 1 on: its guide is the current student's own plan (``student_plan.StudentPlan``),
so that its labels are plans near what the student does (PLATO, Kahn et al. 2017).

Student: frames -> ``FrameEncoder`` (the pixel learners' CNN with a spatial softmax, and
the pusher read from its colour) -> MLP -> tanh (2,); states -> normalised (the round-0
samples' mean and std) -> MLP -> tanh (2,).  Loss: mean squared error to the teacher's
action, both in [-1, 1]^2.

``out`` holds ``model.pt`` (weights), ``run.json`` (settings, the teacher, one history entry
per round) and, after every round, ``checkpoint.pkl`` (``agents.checkpoints``): the student,
Adam's state, the random generators and the aggregate (configurations, goals, labels, and the state
observations; frames are drawn again from the configurations).  The same command rerun on the same ``out`` resumes after the last
finished round (settings, teacher and obs type must match; ``polish`` may differ: a finished
run that was not polished is polished by a rerun with ``polish`` > 0; ``rounds`` may grow:
the run goes on with the next rounds, on the next tasks, and is polished again after them).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from logpush_env.compiled import FRAME_TYPES
from logpush_env.vector_env import make_batched

from .. import checkpoints
from ..evaluation.runs import RUN_FILE
from ..evaluation.suites import get_suite, preset_of
from .student_plan import StudentPlan
from .teacher import load_teacher, teacher_actions, teacher_name
from ..imitation.frame_augment import KINDS, FrameAugment, check_augment
from ..imitation.student_policy import MODEL_FILE, StudentAgent, StudentPolicy, check_obs_type

DEFAULTS = dict(rounds=6, episodes=128, max_steps=300, beta=1.0, decay=0.5, updates=2000, batch_size=256, lr=1e-3,
                hidden=(256, 256), channels=32, shift=2, polish=2000, eval_tasks=100, randomise=None,
                action_noise=0.0, obs_noise=0.0, blur=0.0, edge=0.0, colour=0.0)


def mixture_beta(round_: int, beta: float, decay: float) -> float:
    """The probability that an executed action is the teacher's in round ``round_`` (0-based)."""
    return float(beta) * float(decay) ** int(round_)


def check_settings(**settings) -> dict:
    """DEFAULTS updated by ``settings``, checked: a ValueError names a bad value."""
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown DAgger student setting(s) {sorted(unknown)}; known: {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **settings}
    for name in ("rounds", "episodes", "max_steps", "updates", "batch_size", "channels", "shift", "polish", "eval_tasks"):
        least = 0 if name in ("shift", "polish", "eval_tasks") else 1
        if isinstance(s[name], bool) or not isinstance(s[name], (int, np.integer)) or s[name] < least:
            raise ValueError(f"{name} must be an integer >= {least}, got {s[name]!r}")
    for name, low, high in (("beta", 0.0, 1.0), ("decay", 0.0, 1.0), ("action_noise", 0.0, 1.0), ("obs_noise", 0.0, 1.0)):
        if isinstance(s[name], bool) or not isinstance(s[name], (int, float)) or not low <= s[name] <= high:
            raise ValueError(f"{name} must be a number in [{low}, {high}], got {s[name]!r}")
    check_augment(**{k: s[k] for k in KINDS})
    if not (isinstance(s["lr"], (int, float)) and s["lr"] > 0):
        raise ValueError(f"lr must be a number > 0, got {s['lr']!r}")
    if not all(isinstance(h, (int, np.integer)) and h >= 1 for h in s["hidden"]):
        raise ValueError(f"hidden must be a sequence of integers >= 1, got {s['hidden']!r}")
    s["hidden"] = [int(h) for h in s["hidden"]]
    s["randomise"] = {k: list(v) for k, v in (s["randomise"] or {}).items()} or None
    return s


def render(env_params, obs_type: str, configs, goals) -> np.ndarray:
    """Frames (n, 96, 96, 3) of configurations (n, nq) with goals (n, 3) in ``obs_type``'s style."""
    from logpush_env.gym_raster import render_gym_frames
    from logpush_env.raster import render_frames

    draw = render_gym_frames if obs_type == "gym_pixels" else render_frames
    return np.concatenate([draw(env_params, configs[i : i + 4096], goals[i : i + 4096])
                           for i in range(0, len(configs), 4096)]) if len(configs) else np.zeros((0, 96, 96, 3), np.uint8)


def collect(teacher, student: StudentAgent | None, preset: str, obs_type: str, seeds, rho: float, beta: float,
            max_steps: int, rng, randomise=None, action_noise: float = 0.0) -> dict:
    """One round's rollouts of the mixture (see the module docstring) on consecutive ``seeds``
    (``randomise``: per-copy parameter ranges, drawn from ``rng``; ``action_noise``: the std of
    Gaussian noise added to every executed action, then clipped to [-1, 1]):
    per visited state its configuration (n, nq), goal (n, 3), observation (n, ...) and the
    teacher's label (n, 2); ``teacher_steps``: how many executed actions were the teacher's
    (of ``steps``); ``success`` (E,)."""
    env = make_batched(preset, len(seeds), rho=rho, max_episode_steps=max_steps, obs_type=obs_type,
                       randomise=randomise, randomise_seed=int(rng.integers(2**31)))
    env.seed(int(seeds[0]))
    obs, _ = env.reset()
    teacher.reset()
    if student is not None and getattr(teacher, "guide_weight", 0) > 0:  # the policy-guided teacher
        teacher.guide = StudentPlan(student, env.params, env.config, teacher.options.horizon)
    live, success = np.ones(len(seeds), bool), np.zeros(len(seeds), bool)
    parts = {k: [] for k in ("configs", "goals", "obs", "labels")}
    teacher_steps = steps = 0
    while live.any():
        q, _, goal = env.layout.unpack_state(np.asarray(env.states))
        label = teacher_actions(teacher, env)
        for key, value in (("configs", q), ("goals", goal), ("obs", obs), ("labels", label)):
            parts[key].append(np.asarray(value)[live])
        use_teacher = rng.random(len(seeds)) < beta
        if student is not None and not use_teacher.all():
            action = np.where(use_teacher[:, None], label, student.act(obs))
        else:
            action, use_teacher = label, np.ones(len(seeds), bool)
        teacher_steps, steps = teacher_steps + int((use_teacher & live).sum()), steps + int(live.sum())
        if action_noise:
            action = np.clip(action + rng.normal(0.0, action_noise, action.shape), -1.0, 1.0)
        out = env.step(action)
        ended = live & (out["terminated"] | out["truncated"])
        success |= ended & out["is_success"]
        live &= ~ended
        obs = out["obs"]
    data = {k: np.concatenate(v) for k, v in parts.items()}
    data["labels"] = data["labels"].astype(np.float32)
    return {**data, "teacher_steps": teacher_steps, "steps": steps, "success": success}


def train_round(policy: StudentPolicy, optimizer, obs, labels, updates: int, batch_size: int, generator,
                progress: bool, desc: str, schedule=None, obs_noise: float = 0.0) -> tuple:
    """``updates`` Adam minibatches on (obs, labels) (``schedule``: a learning-rate scheduler
    stepped after each; ``obs_noise``: the std of Gaussian noise added to state observations,
    in units of each feature's std); returns (mean loss of the last tenth, wall s)."""
    policy.train()
    start, losses = time.perf_counter(), []
    labels = torch.from_numpy(labels)
    for _ in tqdm(range(updates), desc=desc, unit="update", disable=not progress, mininterval=2.0):
        batch = torch.randint(0, len(labels), (batch_size,), generator=generator)
        x = torch.from_numpy(obs[batch.numpy()])
        if obs_noise:
            x = x + obs_noise * policy.std * torch.randn(x.shape, generator=generator)
        loss = torch.mean((policy(x, generator) - labels[batch]) ** 2)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if schedule is not None:
            schedule.step()
        losses.append(float(loss.detach()))
    policy.eval()
    return float(np.mean(losses[-max(1, updates // 10):])), time.perf_counter() - start


def train_student(expert, out, obs_type: str = "state", seed: int = 0, progress: bool = True, iterate: str = "chosen",
                  preset: str | None = None, planner_options=None, **settings) -> dict:
    """DAgger from the teacher ``expert`` (``load_teacher``: a stored agent, its
    ``best/`` actor unless ``iterate`` is ``last``; or ``ilqr`` on ``preset``) into ``out``
    (module docstring); settings: DEFAULTS.  Returns run.json's dict."""
    from ..imitation.bc import evaluate_loaded
    s, obs_type = check_settings(**settings), check_obs_type(obs_type)
    teacher = load_teacher(expert, iterate, preset, planner_options)
    preset, rho = preset_of(teacher.env_id), float(teacher.rho)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = {"expert": teacher_name(expert), **({"planner_options": dict(planner_options)} if planner_options else {}),
              "teacher_iterate": teacher.iterate, "obs_type": obs_type, "seed": int(seed),
              **{k: v for k, v in s.items() if k not in ("eval_tasks", "polish", "rounds")}}
    if obs_type in FRAME_TYPES and s["obs_noise"]:
        raise ValueError(f"obs_noise is for state students; frames are random-shifted (shift), got obs_type {obs_type!r}")
    if obs_type not in FRAME_TYPES and any(s[k] for k in KINDS):
        raise ValueError(f"{list(KINDS)} augment frames; obs_type {obs_type!r} has none")
    probe = make_batched(preset, 1, rho=rho, randomise=s["randomise"])  # checks the ranges
    probe.seed(0)
    n_obs = int(probe.reset()[0].shape[1])
    torch.manual_seed(int(seed))
    policy = StudentPolicy(obs_type, n_obs, s["hidden"], s["channels"], s["shift"],
                           FrameAugment(**{k: s[k] for k in KINDS}))
    optimizer = torch.optim.Adam(policy.parameters(), lr=s["lr"])
    generator = torch.Generator().manual_seed(int(seed))
    rng = np.random.default_rng(seed)
    agg = {"configs": np.zeros((0, probe.params.nq)), "goals": np.zeros((0, 3)), "labels": np.zeros((0, 2), np.float32)}
    history, first = [], 0
    checkpoint = checkpoints.load(out / checkpoints.CHECKPOINT_FILE, record)
    if checkpoint is not None:
        policy.load_state_dict(checkpoint["policy"])
        optimizer.load_state_dict(checkpoint["optimizer"])
        generator.set_state(checkpoint["generator"])
        rng.bit_generator.state = checkpoint["rng"]
        agg, history, first = checkpoint["aggregate"], checkpoint["history"], checkpoint["round"] + 1
        if s["rounds"] < first:
            raise ValueError(f"rounds must be at least the {first} rounds already run in {str(out)!r}, got {s['rounds']}")
    # a finished run that gets more rounds is polished again after them
    polished = checkpoint.get("polished", 0) if checkpoint is not None and first == s["rounds"] else 0
    frames = obs_type in FRAME_TYPES
    if not frames:
        agg.setdefault("obs", np.zeros((0, n_obs), np.float32))
    obs_all = render(probe.params, obs_type, agg["configs"], agg["goals"]) if frames else agg["obs"]
    student = StudentAgent(policy, obs_type, teacher.env_id, rho)
    seeds = get_suite(f"{preset}/demos", s["rounds"] * s["episodes"]).seeds
    for r in range(first, s["rounds"]):
        start = time.perf_counter()
        beta = mixture_beta(r, s["beta"], s["decay"])
        chunk = seeds[r * s["episodes"] : (r + 1) * s["episodes"]]
        data = collect(teacher, student if r else None, preset, obs_type, chunk, rho, beta, s["max_steps"], rng,
                       s["randomise"], s["action_noise"])
        rollout_s = time.perf_counter() - start
        for key in agg:
            agg[key] = np.concatenate([agg[key], data[key]])
        obs_all = np.concatenate([obs_all, data["obs"]]) if frames else agg["obs"]
        if r == 0 and not frames:
            policy.mean.copy_(torch.from_numpy(obs_all.mean(0)))
            policy.std.copy_(torch.from_numpy(obs_all.std(0) + 1e-6))
        loss, train_s = train_round(policy, optimizer, obs_all, agg["labels"], s["updates"], s["batch_size"],
                                    generator, progress, f"dagger round {r}", obs_noise=s["obs_noise"])
        history.append({"round": r, "beta": beta, "tasks": [int(chunk[0]), int(chunk[-1])],
                        "rollout_success": float(data["success"].mean()),
                        "teacher_share": data["teacher_steps"] / max(data["steps"], 1),
                        "new_samples": int(len(data["labels"])), "samples": int(len(agg["labels"])),
                        "rollout_s": rollout_s, "training_s": train_s, "loss": loss})
        torch.save(policy.state_dict(), out / MODEL_FILE)
        checkpoints.save(out / checkpoints.CHECKPOINT_FILE, record,
                         {"round": r, "policy": policy.state_dict(), "optimizer": optimizer.state_dict(),
                          "generator": generator.get_state(), "rng": rng.bit_generator.state, "aggregate": agg,
                          "history": history})
        if progress:
            h = history[-1]
            print(f"round {r}: beta {beta:.3f}, rollout success {h['rollout_success']:.2f}, "
                  f"{h['samples']} samples, loss {loss:.2e}, {rollout_s:.0f} s rollout, {train_s:.0f} s training")
    if s["polish"] and not polished:
        for group in optimizer.param_groups:
            group["lr"] = s["lr"]
        decay = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda k: max(0.0, 1.0 - k / s["polish"]))
        loss, train_s = train_round(policy, optimizer, obs_all, agg["labels"], s["polish"], s["batch_size"],
                                    generator, progress, "dagger polish", decay, obs_noise=s["obs_noise"])
        history.append({"round": "polish", "updates": s["polish"], "samples": int(len(agg["labels"])),
                        "rollout_s": 0.0, "training_s": train_s, "loss": loss})
        torch.save(policy.state_dict(), out / MODEL_FILE)
        checkpoints.save(out / checkpoints.CHECKPOINT_FILE, record,
                         {"round": s["rounds"] - 1, "policy": policy.state_dict(), "optimizer": optimizer.state_dict(),
                          "generator": generator.get_state(), "rng": rng.bit_generator.state, "aggregate": agg,
                          "history": history, "polished": s["polish"]})
    summary = {"algo": "dagger", "env_id": teacher.env_id, "preset": preset, "rho": rho, "obs_type": obs_type,
               "n_obs": n_obs, "teacher": teacher_name(expert), "teacher_iterate": teacher.iterate,
               **({"planner_options": dict(planner_options)} if planner_options else {}), "seed": int(seed), "settings": s,
               "samples": int(len(agg["labels"])), "history": history,
               "wall_time_s": float(sum(h["rollout_s"] + h["training_s"] for h in history)),
               "versions": {"torch": torch.__version__}}
    (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
    if s["eval_tasks"]:
        result = evaluate_loaded(student, out, s["eval_tasks"], progress=progress)
        summary["test_success"], summary["test_success_ci95"] = result["success_rate"], result["success_rate_ci95"]
        summary["act_us_per_step"] = _act_time(student, obs_all[: min(len(obs_all), 100)])
        (out / RUN_FILE).write_text(json.dumps(summary, indent=2))
    return summary


def _act_time(agent: StudentAgent, batch) -> float:
    """Microseconds per batched ``act`` call on ``batch`` (median of 20)."""
    agent.act(batch)
    times = []
    for _ in range(20):
        start = time.perf_counter()
        agent.act(batch)
        times.append(time.perf_counter() - start)
    return 1e6 * float(np.median(times))
