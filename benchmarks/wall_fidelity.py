"""gym-pusht's arena walls in the fitted model, measured (issue 51).

Records gym-pusht episodes (through the bridge, ``logpush_env.gym_pusht``) of a scripted
pusher that drives the T into the arena's walls and corners (``WallPusher``), classifies
every window of ``--window`` steps by how close the T's outline comes to a wall's inner face
(``classify``: far, near, touch, through) and reports the block position error after the
window, predicted open loop by ``logpush_env.model_fit.rollout``, of ``pusht_gym`` without
walls and with ``walls=gym_arena_walls()``, on each class; and how often, under what push
(the pusher's speed, its overlap with the T), gym-pusht's walls let the T through.

    python benchmarks/wall_fidelity.py [--episodes 40] [--steps 150] [--refit]
                                       [--train-episodes 80] [--iterations 300] [--seed 0] [--out DIR]

``--refit``: fits k_a, inertia, rho and com_y of ``pusht_gym`` with gym-pusht's walls
(``model_fit.fit`` from the preset's values) on windows of training episodes (seeds
``TRAIN_SEEDS``, disjoint from the held-out ``HELD_OUT_SEEDS``) that do not pass through a
wall, together with the stored calibration recording's fit episodes (the random pushes
away from the walls), and reports the held-out errors of the refit too.  ``--out``: writes
``wall_fidelity.json`` (and with ``--refit`` ``refit.json``, the fitted values) and
``windows.npz`` (a few held-out windows of each class, for the test).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from functools import partial
from pathlib import Path

import numpy as np

HELD_OUT_SEEDS = range(700_000, 700_040)  # no other part of the project resets gym-pusht with these
TRAIN_SEEDS = range(710_000, 710_080)
WINDOW = 10
FAR_PX = 20.0  # a window whose T stays more than this from every wall's inner face is "far"
TOUCH_PX = 1.0  # ... that comes within this of a face (and no further than THROUGH_PX past it) "touch"
THROUGH_PX = 5.0  # ... whose T's outline goes more than this past a face "through"
CLASSES = ("far", "near", "touch", "through")
FIT_NAMES = ("k_a", "inertia", "rho", "com_y")
CALIBRATION_RECORDING = Path(__file__).resolve().parents[1] / "docs" / "calibration" / "recording.npz"


def arena_box():
    """gym-pusht's arena in LogPush's frame: (x_low, x_high, y_low, y_high), m (the walls' inner faces)."""
    from logpush_env.params import gym_arena_walls

    bounds = {}
    for nx, ny, d in gym_arena_walls():  # n . x >= d
        if nx > 0.5:
            bounds["x_low"] = d
        elif nx < -0.5:
            bounds["x_high"] = -d
        elif ny > 0.5:
            bounds["y_low"] = d
        else:
            bounds["y_high"] = -d
    return bounds["x_low"], bounds["x_high"], bounds["y_low"], bounds["y_high"]


def clearance_px(qs, boxes) -> np.ndarray:
    """The signed distance (px; negative: past the face) from the T's outline (its 8 corners,
    i.e. its bounding box) at each state of ``qs`` (..., nq) to the nearest of gym-pusht's
    walls' inner faces (``gym_frame.WALLS_PX``)."""
    from logpush_env.coverage import outline
    from logpush_env.gym_frame import SCALE, WALLS_PX

    qs = np.asarray(qs, float)
    corners = outline(boxes)  # (8, 2), block frame, m
    c, s = np.cos(qs[..., 4])[..., None], np.sin(qs[..., 4])[..., None]
    x = qs[..., 2:3] + c * corners[:, 0] - s * corners[:, 1]
    y = qs[..., 3:4] + s * corners[:, 0] + c * corners[:, 1]
    # LogPush's frame is gym-pusht's reflected through a point and scaled: distances to the faces are the same, / SCALE
    x_low, x_high, y_low, y_high = arena_box()
    gaps = np.stack([x - x_low, x_high - x, y - y_low, y_high - y], -1)  # (..., 8, 4), m
    del WALLS_PX
    return SCALE * gaps.min(axis=(-1, -2))


def classify(clearances, far_px: float = FAR_PX, touch_px: float = TOUCH_PX, through_px: float = THROUGH_PX) -> str:
    """The class of a window from the clearances (px, ``clearance_px``) of its states."""
    low = float(np.min(clearances))
    if low < -through_px:
        return "through"
    if low <= touch_px:
        return "touch"
    return "far" if low > far_px else "near"


def window_labels(recording, boxes, length: int = WINDOW, **thresholds) -> np.ndarray:
    """The class of every window of ``length`` steps of ``recording``, in the order of
    ``Recording.windows(length)``."""
    labels = []
    for qs, acts in zip(recording.qs, recording.actions):
        gaps = clearance_px(qs, boxes)
        labels += [classify(gaps[t : t + length + 1], **thresholds) for t in range(len(acts) - length + 1)]
    return np.array(labels)


def pusher_overlap_mm(qs, boxes, radius: float) -> np.ndarray:
    """How deep (mm) the pusher's disk overlaps the T at each state of ``qs`` (0 if apart)."""
    from shapely.affinity import affine_transform
    from shapely.geometry import Point, box
    from shapely.ops import unary_union

    shape = unary_union([box(cx - hx, cy - hy, cx + hx, cy + hy) for cx, cy, hx, hy in boxes])
    depths = []
    for q in np.asarray(qs, float):
        c, s = math.cos(q[4]), math.sin(q[4])
        t = affine_transform(shape, [c, -s, s, c, q[2], q[3]])
        p = Point(q[0], q[1])
        signed = -t.exterior.distance(p) if t.contains(p) else t.distance(p)
        depths.append(max(0.0, radius - signed))
    return 1e3 * np.array(depths)


class WallPusher:
    """A scripted pusher that drives the T into gym-pusht's walls and corners.  Every
    ``segment`` steps it picks a target, a point ``beyond`` m past a wall (random along it)
    or a corner, and a pushing speed (action norm, uniform in ``speeds``); it goes round the block
    at full speed to a point behind it (away from the target), then drives through the block's centre toward
    the target, and keeps pushing once the T is at the wall; in a ``press_share`` of the
    segments it keeps heading for the target once it has started pushing, however deep it
    gets into the T (the pushes that send the T through gym-pusht's walls).  Reads the env's ``unwrapped.q``."""

    def __init__(self, env, seed: int = 0, segment: int = 50, speeds=(0.3, 1.0), beyond: float = 0.05,
                 standoff: float = 0.17, noise: float = 0.15, corner_share: float = 0.4, press_share: float = 0.5):
        self.env, self.segment, self.speeds, self.beyond = env, segment, speeds, beyond
        self.standoff, self.noise, self.corner_share, self.press_share = standoff, noise, corner_share, press_share
        self.rng = np.random.default_rng(seed)
        self.box = arena_box()
        self.reset()

    def reset(self) -> None:
        self._steps, self.target, self.speed, self.press, self.pushing = 0, None, 1.0, False, False

    def _pick(self) -> None:
        x_low, x_high, y_low, y_high = self.box
        b, rng = self.beyond, self.rng
        if rng.uniform() < self.corner_share:
            self.target = np.array([rng.choice([x_low - b, x_high + b]), rng.choice([y_low - b, y_high + b])])
        else:
            along = rng.uniform(0.15, 0.85)
            side = rng.integers(4)
            x, y = x_low + along * (x_high - x_low), y_low + along * (y_high - y_low)
            self.target = np.array([[x_low - b, y], [x_high + b, y], [x, y_low - b], [x, y_high + b]][side])
        self.speed = rng.uniform(*self.speeds)
        self.press, self.pushing = rng.uniform() < self.press_share, False

    def act(self, obs=None) -> np.ndarray:
        q = np.asarray(self.env.unwrapped.q, float)
        if self._steps % self.segment == 0:
            self._pick()
        self._steps += 1
        pusher, block = q[:2], q[2:4]
        way = self.target - block
        direction = way / max(np.linalg.norm(way), 1e-9)
        behind = block - self.standoff * direction
        rel = pusher - block
        along, speed = float(rel @ direction), 1.0  # staging at full speed, pushing at the segment's
        lateral = float(rel @ np.array([-direction[1], direction[0]]))
        if (along < -0.05 and abs(lateral) < 0.04) or (self.press and self.pushing):
            # behind the block: push through its centre, on to the target (pressing: on, however deep)
            heading, speed, self.pushing = block + 0.05 * direction - pusher, self.speed, True
        elif np.linalg.norm(rel) < self.standoff:  # beside or ahead of it: out and round
            out = rel / max(np.linalg.norm(rel), 1e-9)
            round_ = np.array([-out[1], out[0]]) * (1.0 if lateral >= 0 else -1.0)  # toward the far side
            heading = out + round_
        else:
            heading = behind - pusher
            # if the straight way passes the block closer than the standoff, go round it
            t = np.clip(-(rel @ heading) / max(heading @ heading, 1e-12), 0.0, 1.0)
            if np.linalg.norm(rel + t * heading) < self.standoff - 0.01 and t < 1.0:
                out = rel / max(np.linalg.norm(rel), 1e-9)
                heading = np.array([-out[1], out[0]]) * (1.0 if lateral >= 0 else -1.0)
        heading = heading / max(np.linalg.norm(heading), 1e-9) + self.noise * self.rng.standard_normal(2)
        return np.clip(speed * heading / max(np.linalg.norm(heading), 1e-9), -1.0, 1.0)


def record_walls(seeds, steps: int, progress: bool = True, seed: int = 0):
    from logpush_env import model_fit as C
    from logpush_env.gym_pusht import GymPushTEnv

    env = GymPushTEnv(model="pusht_gym")
    recording = C.record(env, WallPusher(env, seed=seed), seeds, steps, progress)
    env.close()
    return recording


def predict(params, starts, actions, chunk: int = 1024) -> np.ndarray:
    import jax

    from logpush_env import model_fit as C

    run = jax.jit(jax.vmap(partial(C.rollout, params)))
    out = [np.asarray(run(starts[i : i + chunk], actions[i : i + chunk])) for i in range(0, len(starts), chunk)]
    return np.concatenate(out)


def errors_by_class(params, windows, labels) -> dict:
    """Per class: windows, 10-step block position error (mm mean, median), angle error (deg
    mean), and the deepest the predicted T goes past a wall (px, the least clearance)."""
    from logpush_env import model_fit as C

    starts, actions, after = windows
    predicted = predict(params, starts, actions)
    position, angle = (np.asarray(e) for e in C.pose_errors(predicted[:, -1], after[:, -1]))
    predicted_gap = clearance_px(predicted, params.boxes).min(axis=1)
    table = {}
    for name in CLASSES + ("all",):
        pick = labels == name if name != "all" else np.ones(len(labels), bool)
        if not pick.any():
            table[name] = {"windows": 0}
            continue
        table[name] = {"windows": int(pick.sum()), "position_mm_mean": float(position[pick].mean()),
                       "position_mm_median": float(np.median(position[pick])),
                       "angle_deg_mean": float(angle[pick].mean()),
                       "predicted_least_clearance_px": float(predicted_gap[pick].min())}
    return table


def leak_table(recording, params, speed_bins=(0, 5, 10, 15, 20.5), overlap_bins=(0, 0.5, 2, 5, 10, 100)) -> dict:
    """Wall steps (the T within TOUCH_PX of a face at the step's start or end): how often the
    step ends with the T more than THROUGH_PX past a face, by the pusher's speed (mm per
    step, its displacement over the step) and by its overlap with the T at the step's end (mm)."""
    rows = []
    for qs in recording.qs:
        gap = clearance_px(qs, params.boxes)
        overlap = pusher_overlap_mm(qs, params.boxes, params.pusher_radius)
        speed = 1e3 * np.linalg.norm(np.diff(qs[:, :2], axis=0), axis=1)
        wall = (gap[:-1] <= TOUCH_PX) | (gap[1:] <= TOUCH_PX)
        for t in np.flatnonzero(wall):
            rows.append((speed[t], overlap[t + 1], gap[t + 1] < -THROUGH_PX, -gap[t + 1]))
    rows = np.array(rows, float).reshape(-1, 4)
    speed, overlap, through, depth = rows.T
    through = through.astype(bool)

    def binned(values, bins, unit):
        out = []
        for lo, hi in zip(bins[:-1], bins[1:]):
            pick = (values >= lo) & (values < hi)
            if pick.any():
                out.append({"bin": f"{lo:g}-{hi:g} {unit}", "steps": int(pick.sum()),
                            "through_share": float(through[pick].mean()),
                            "depth_px_median": float(np.median(depth[pick])), "depth_px_max": float(depth[pick].max())})
        return out

    episodes_through = sum(bool((clearance_px(qs, params.boxes) < -THROUGH_PX).any()) for qs in recording.qs)
    return {"wall_steps": int(len(rows)), "through_steps": int(through.sum()),
            "through_share": float(through.mean()) if len(rows) else 0.0,
            "episodes_with_through": int(episodes_through), "episodes": len(recording.qs),
            "deepest_px": float(depth.max()) if len(rows) else 0.0,
            "by_pusher_speed": binned(speed, speed_bins, "mm/step"),
            "by_pusher_overlap": binned(overlap, overlap_bins, "mm")}


def refit(base, train, iterations: int, learning_rate: float, length: int, seed: int = 0, progress: bool = True):
    """``base``'s FIT_NAMES fitted from its values on the windows of ``train`` and of the
    stored calibration recording's fit episodes that ``logpush calibrate`` keeps for it
    (``agents.calibrate.wall_keep``): with walls, every window whose T does not go more than
    5 px past a wall (the model's walls hold); without, those 1 cm or more from every wall."""
    from agents.calibrate import wall_keep
    from logpush_env import model_fit as C

    keep = wall_keep(base)
    sets = [train]
    if CALIBRATION_RECORDING.exists():
        sets.append(C.Recording.load(CALIBRATION_RECORDING).split(0.25, 0)[0])  # the calibration's own fit split
    merged = C.Recording([q for r in sets for q in r.qs], [a for r in sets for a in r.actions])
    return C.fit(base, FIT_NAMES, merged, length, iterations, learning_rate, seed=seed, keep=keep, progress=progress)


def calibration_held_out(models: dict, length: int) -> dict:
    """Each model's 10-step errors on the stored calibration recording's held-out episodes
    (the windows 1 cm or more from gym-pusht's walls, as docs/calibration.md reports them)."""
    from agents.calibrate import wall_keep
    from logpush_env import model_fit as C

    if not CALIBRATION_RECORDING.exists():
        return {}
    held = C.Recording.load(CALIBRATION_RECORDING).split(0.25, 0)[1]
    keep = wall_keep(next(iter(models.values())).replace(walls=()))
    return {name: C.prediction_errors(params, held, length, keep) for name, params in models.items()}


def touch_by_depth(params, windows, labels, held_out, length: int, bins=(-THROUGH_PX, -1.0, -0.3, TOUCH_PX)) -> list:
    """The touch windows' 10-step error of ``params`` by how deep gym-pusht's T goes into the
    wall in the window (its least clearance, px)."""
    from logpush_env import model_fit as C

    least = np.concatenate([[clearance_px(qs, params.boxes)[t : t + length + 1].min() for t in range(len(a) - length + 1)]
                            for qs, a in zip(held_out.qs, held_out.actions)])
    starts, actions, after = windows
    pick = labels == "touch"
    predicted = predict(params, starts[pick], actions[pick])
    position = np.asarray(C.pose_errors(predicted[:, -1], after[pick][:, -1])[0])
    rows = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        sel = (least[pick] >= lo) & (least[pick] < hi + (1e-9 if hi == bins[-1] else 0.0))
        if sel.any():
            rows.append({"least_clearance_px": [lo, hi], "windows": int(sel.sum()),
                         "position_mm_mean": float(position[sel].mean()),
                         "position_mm_median": float(np.median(position[sel]))})
    return rows


def markdown(results: dict) -> str:
    lines = ["| model | " + " | ".join(f"{c} (windows)" for c in CLASSES) + " |",
             "|---|" + "---|" * len(CLASSES)]
    models = results["models"]
    counts = {c: models[next(iter(models))][c]["windows"] for c in CLASSES}
    lines[0] = "| model | " + " | ".join(f"{c} ({counts[c]})" for c in CLASSES) + " |"
    for name, table in models.items():
        cells = []
        for c in CLASSES:
            row = table[c]
            cells.append("-" if not row["windows"] else f"{row['position_mm_mean']:.1f} / {row['position_mm_median']:.1f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def leak_markdown(leak: dict) -> str:
    lines = [f"wall steps {leak['wall_steps']}, through (> {THROUGH_PX:g} px past a face) {leak['through_steps']} "
             f"({100 * leak['through_share']:.0f}%), episodes with a pass-through {leak['episodes_with_through']} of "
             f"{leak['episodes']}, deepest {leak['deepest_px']:.1f} px", "",
             "| push | wall steps | through | T past the face, median / max px |", "|---|---:|---:|---|"]
    for key in ("by_pusher_speed", "by_pusher_overlap"):
        for row in leak[key]:
            label = ("speed " if key == "by_pusher_speed" else "overlap ") + row["bin"]
            lines.append(f"| {label} | {row['steps']} | {100 * row['through_share']:.0f}% | "
                         f"{row['depth_px_median']:.1f} / {row['depth_px_max']:.1f} |")
    return "\n".join(lines)


STORED = {"far": 4, "near": 4, "touch": 16, "through": 8}  # held-out windows of each class kept for the test


def store_windows(path, windows, labels, counts=None, seed: int = 0) -> None:
    """A few held-out windows of each class, drawn at random (starts, actions, recorded states, labels)."""
    rng = np.random.default_rng(seed)
    counts = STORED if counts is None else counts
    pick = np.concatenate([rng.permutation(np.flatnonzero(labels == c))[: counts[c]] for c in CLASSES])
    starts, actions, after = windows
    np.savez_compressed(path, starts=starts[pick], actions=actions[pick], after=after[pick], labels=labels[pick])


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=len(HELD_OUT_SEEDS), help="held-out episodes")
    parser.add_argument("--steps", type=int, default=150, help="steps per episode")
    parser.add_argument("--window", type=int, default=WINDOW)
    parser.add_argument("--refit", action="store_true")
    parser.add_argument("--train-episodes", type=int, default=len(TRAIN_SEEDS))
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--learning-rate", type=float, default=0.02)
    parser.add_argument("--seed", type=int, default=0, help="the refit's minibatch draws")
    parser.add_argument("--refit-values", default=None, help="a refit.json to evaluate instead of refitting")
    parser.add_argument("--out", default=None)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    progress = not args.no_progress

    from logpush_env import model_fit as C
    from logpush_env.params import gym_arena_walls, preset

    start = time.perf_counter()
    held_out = record_walls(HELD_OUT_SEEDS[: args.episodes], args.steps, progress, seed=0)
    base = preset("pusht_gym")
    windows = held_out.windows(args.window)
    labels = window_labels(held_out, base.boxes, args.window)
    print("windows:", {c: int((labels == c).sum()) for c in CLASSES}, flush=True)
    models = {"pusht_gym": base, "pusht_gym, walls": preset("pusht_gym", walls=gym_arena_walls())}
    fitted = fitted_no_walls = None
    if args.refit or args.refit_values:
        if args.refit_values:
            fitted = json.loads(Path(args.refit_values).read_text())["values"]
        else:
            train = record_walls(TRAIN_SEEDS[: args.train_episodes], args.steps, progress, seed=1)
            params, _ = refit(models["pusht_gym, walls"], train, args.iterations, args.learning_rate,
                              args.window, seed=args.seed, progress=progress)
            fitted = {n: float(getattr(params, n)) for n in FIT_NAMES}
            # the control: the same refit without walls, the windows near them left out as before
            params, _ = refit(base, train, args.iterations, args.learning_rate, args.window, seed=args.seed,
                              progress=progress)
            fitted_no_walls = {n: float(getattr(params, n)) for n in FIT_NAMES}
            models["pusht_gym refit without walls"] = preset("pusht_gym", **fitted_no_walls)
        models["pusht_gym, walls, refit"] = preset("pusht_gym", walls=gym_arena_walls(), **fitted)
    results = {"held_out_seeds": [HELD_OUT_SEEDS[0], HELD_OUT_SEEDS[0] + args.episodes - 1],
               "episodes": args.episodes, "steps": args.steps, "window": args.window,
               "thresholds_px": {"far": FAR_PX, "touch": TOUCH_PX, "through": THROUGH_PX}, "models": {}}
    for name, params in models.items():
        print(f"predicting {len(labels)} windows: {name}", flush=True)
        results["models"][name] = errors_by_class(params, windows, labels)
    results["touch_by_depth"] = {name: touch_by_depth(params, windows, labels, held_out, args.window)
                                 for name, params in models.items()}
    print("calibration held-out windows", flush=True)
    results["calibration_held_out_10_step"] = calibration_held_out(models, args.window)
    results["leak"] = leak_table(held_out, base)
    if fitted is not None:
        results["refit"] = {"values": fitted, "names": list(FIT_NAMES),
                            "train_seeds": [TRAIN_SEEDS[0], TRAIN_SEEDS[0] + args.train_episodes - 1],
                            "iterations": args.iterations, "learning_rate": args.learning_rate, "seed": args.seed,
                            "calibration_fit_episodes": CALIBRATION_RECORDING.exists(),
                            "without_walls_values": fitted_no_walls}
    results["wall_time_s"] = time.perf_counter() - start
    results["machine"] = {"cpus": os.cpu_count(), "load_average": [round(v, 2) for v in os.getloadavg()],
                          "platform": platform.platform(terse=True), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    print()
    print(f"10-step block position error, mm (mean / median), held-out seeds {results['held_out_seeds']}:")
    print(markdown(results))
    print()
    print("touch windows by the least clearance of gym-pusht's T (px): 10-step error mm, mean / median")
    for name, rows in results["touch_by_depth"].items():
        print(f"  {name}: " + ", ".join(f"[{r['least_clearance_px'][0]:g}, {r['least_clearance_px'][1]:g}] "
                                       f"({r['windows']}) {r['position_mm_mean']:.1f} / {r['position_mm_median']:.1f}"
                                       for r in rows))
    if results["calibration_held_out_10_step"]:
        print("calibration recording's held-out windows (1 cm or more from the walls), 10-step mm mean / median:")
        for name, row in results["calibration_held_out_10_step"].items():
            print(f"  {name}: {row['position_mm_mean']:.2f} / {row['position_mm_median']:.2f} ({row['windows']} windows)")
    print()
    print(leak_markdown(results["leak"]))
    print(f"\n{results['wall_time_s']:.0f} s, load average {results['machine']['load_average']}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "wall_fidelity.json").write_text(json.dumps(results, indent=2))
        store_windows(out / "windows.npz", windows, labels)
        if fitted is not None and not args.refit_values:
            (out / "refit.json").write_text(json.dumps({"preset": "pusht_gym", "walls": "gym_arena_walls()",
                                                        **results["refit"]}, indent=2))
    del C
    return results


if __name__ == "__main__":
    main()
