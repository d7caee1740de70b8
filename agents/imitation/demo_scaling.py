"""How far LogPush-made demonstrations take Diffusion Policy in gym-pusht: success against the
number of demonstration episodes, one line per teacher (``SOURCES``), beside the results of
policies trained on the 206 human episodes.

Each point is a stored ``diffusion_pusht`` model (``run.json``: its dataset and episode
count) and its plain gym-pusht evaluation (``EVAL_DIR/summary.json``, written by
``logpush evaluate --world gym-pusht --out <model>/EVAL_DIR``).  The acting study's
evaluations of a stored model with other acting settings (``logpush evaluate --act``) are
``<model>/ACTING_DIR/<name>/summary.json`` (``acting_rows``).
"""
from __future__ import annotations

import json
from pathlib import Path

from ..evaluation.figures import save_figure
from ..evaluation.runs import RUN_FILE

EVAL_DIR = "gym_pusht_eval"
ACTING_DIR = "acting"
SOURCES = {  # stored model name prefix -> the teacher whose demonstrations it learned
    "diffusion_pusht_mpc_": "iLQR MPC, recorded in gym-pusht",
    "diffusion_pusht_shac_": "SHAC actor, made in LogPush's pusht_gym and exported",
    "diffusion_pusht_shacm97_": "SHAC actor, each episode on to coverage 0.97, made in LogPush and exported",
}
HUMAN_ANCHORS = (  # (label, pc_success / 100): policies trained on the 206 human episodes, in gym-pusht
    ("LeRobot diffusion_pusht (206 human episodes, 500 episodes)", 0.654),
    ("Diffusion Policy's weights / VQ-BeT in gym-pusht", 0.60),
)


def source_of(name: str) -> str:
    """The teacher of the stored model ``name`` (``SOURCES``)."""
    for prefix, source in SOURCES.items():
        if name.startswith(prefix):
            return source
    raise ValueError(f"{name!r} is not a model of LogPush-made demonstrations (names start with {sorted(SOURCES)})")


def scaling_rows(model_dirs) -> list:
    """One row per evaluated model: its teacher, dataset, episodes, samples, gradient steps,
    training time (s) and LeRobot's two metrics over its evaluation episodes, by teacher (in
    ``SOURCES``' order) and episode count."""
    rows = []
    for folder in map(Path, model_dirs):
        run = json.loads((folder / RUN_FILE).read_text())
        result = json.loads((folder / EVAL_DIR / "summary.json").read_text())
        rows.append({"model": folder.name, "source": source_of(folder.name), "dataset": run["dataset"], "episodes": run["episodes"],
                     "samples": run["samples"], "gradient_steps": run["gradient_steps"],
                     "training_s": run["wall_time_s"], "eval_episodes": result["episodes"],
                     "first_seed": result["first_seed"], "pc_success": result["pc_success"],
                     "avg_max_reward": result["avg_max_reward"]})
    order = list(SOURCES.values())
    return sorted(rows, key=lambda row: (order.index(row["source"]), row["episodes"]))


def scaling_table(rows) -> str:
    """The rows as a markdown table."""
    lines = ["| model | teacher | demonstrations (episodes / steps) | gradient steps | training | gym-pusht episodes "
             "(seeds) | pc_success | avg_max_reward |", "|---|---|---|---:|---:|---|---:|---:|"]
    lines += [f"| {r['model']} | {r['source']} | {r['episodes']} / {r['samples']} | {r['gradient_steps']} | "
              f"{r['training_s'] / 60:.0f} min | {r['eval_episodes']} ({r['first_seed']}-"
              f"{r['first_seed'] + r['eval_episodes'] - 1}) | {r['pc_success']:.1f} | {r['avg_max_reward']:.3f} |"
              for r in rows]
    return "\n".join(lines) + "\n"


def scaling_figure(rows, path) -> Path:
    """Success (pc_success / 100) and avg_max_reward against demonstration episodes (log
    scale), one colour per teacher (its line through the shortest training of each episode
    count; the same data trained longer as stars), with the human-data anchors as lines;
    saved at ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for index, source in enumerate(dict.fromkeys(r["source"] for r in rows)):
        mine = [r for r in rows if r["source"] == source]
        line = [min((r for r in mine if r["episodes"] == n), key=lambda r: r["gradient_steps"])
                for n in dict.fromkeys(r["episodes"] for r in mine)]  # per episode count the shortest training
        x, colour = [r["episodes"] for r in line], f"C{index}"
        ax.plot(x, [r["pc_success"] / 100 for r in line], "o-", color=colour, label=f"pc_success: {source}")
        ax.plot(x, [r["avg_max_reward"] for r in line], "s--", color=colour, label=f"avg_max_reward: {source}")
        for r in (r for r in mine if r not in line):  # the same data trained longer
            ax.plot(r["episodes"], r["pc_success"] / 100, "*", color=colour, markersize=11,
                    label=f"pc_success, {r['gradient_steps']:,} gradient steps ({r['model']})")
    for (label, value), style in zip(HUMAN_ANCHORS, (":", "-.")):
        ax.axhline(value, color="gray", linestyle=style, label=label)
    ax.set(xscale="log" if rows else "linear", xlabel="demonstration episodes", ylabel="score in gym-pusht", ylim=(0, 1.02),
           title="Diffusion Policy (keypoints) in plain gym-pusht")
    ax.legend(fontsize=7, loc="lower right")
    return save_figure(fig, path, dpi=120)


def acting_rows(model_dirs) -> list:
    """One row per evaluation under ``<model>/ACTING_DIR`` (and the model's own ``EVAL_DIR``,
    its trained acting): model, executed chunk length, DDIM steps, seeds, episodes, LeRobot's two
    metrics, by model, seeds and settings."""
    rows = []
    for folder in map(Path, model_dirs):
        trained = json.loads((folder / RUN_FILE).read_text())["settings"]
        for path in [folder / EVAL_DIR / "summary.json", *sorted((folder / ACTING_DIR).glob("*/summary.json"))]:
            if not path.is_file():
                continue
            result = json.loads(path.read_text())
            acting = {"execute": trained["execute"], "inference_steps": trained["inference_steps"],
                      **result.get("acting", {})}
            rows.append({"model": folder.name, **acting, "first_seed": result["first_seed"],
                         "episodes": result["episodes"], "pc_success": result["pc_success"],
                         "avg_max_reward": result["avg_max_reward"]})
    return sorted(rows, key=lambda r: (r["model"], r["first_seed"], -r["execute"], r["inference_steps"]))


def acting_table(rows) -> str:
    """``acting_rows`` as a markdown table."""
    lines = ["| model | executed steps per chunk | DDIM steps | gym-pusht episodes (seeds) | pc_success | "
             "avg_max_reward |", "|---|---:|---:|---|---:|---:|"]
    lines += [f"| {r['model']} | {r['execute']} | {r['inference_steps']} | {r['episodes']} ({r['first_seed']}-"
              f"{r['first_seed'] + r['episodes'] - 1}) | {r['pc_success']:.1f} | {r['avg_max_reward']:.3f} |"
              for r in rows]
    return "\n".join(lines) + "\n"
