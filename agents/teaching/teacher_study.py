"""What makes a planner a good teacher: one DAgger student (its network and settings) and one
label budget, taught by each variant of the teacher in ``VARIANTS``, judged in gym-pusht; and,
the same way, what each frame augmentation does for one pixel student (``AUGMENT_VARIANTS``).

A variant's stored student is ``models/<name>`` (``logpush train --algo dagger``), its gym-pusht
evaluation ``models/<name>/<eval_dir>/summary.json`` (``logpush evaluate --world gym-pusht``).
``study_rows`` reads both; ``study_table`` and ``study_figure`` show student success against the
variant, beside the student's training loss on the teacher's own states (round 0: the teacher's
rollouts only), the measure of how learnable the labels are.
"""
from __future__ import annotations

import json
import textwrap
from pathlib import Path

from ..imitation.demo_scaling import EVAL_DIR

VARIANTS = (  # (stored student, the teacher variant)
    ("student_pusht_gym_shacchosen_small_state", "SHAC actor (reference)"),
    ("student_pusht_gym_ilqrfresh_state", "iLQR, state-determined, plans at the preset's rho"),
    ("student_pusht_gym_ilqrfresh_rho1e-2_state", "iLQR, state-determined, plans at rho 1e-2"),
    ("student_pusht_gym_ilqrfresh_rho1e-3_state", "iLQR, state-determined, plans at rho 1e-3"),
    ("student_pusht_gym_ilqrfresh_rho1e-4_state", "iLQR, state-determined, plans at rho 1e-4"),
    ("student_pusht_gym_ilqrguided_state", "iLQR, state-determined, policy-guided by the student (guide weight 1)"),
    ("student_pusht_gym_ilqrguided_w10_state", "iLQR, state-determined, policy-guided by the student (guide weight 10)"),
    ("student_pusht_gym_ilqrsmooth_state", "iLQR, state-determined, averaged over 4 translations of 1 mm"),
)
AUGMENT_VARIANTS = (  # (stored pixel student, its augmentation): one small budget, the near-hard SHAC teacher
    ("student_pusht_gym_shacchosen_small_gym_pixels", "random shift 2 (the default)"),
    ("student_pusht_gym_shacchosen_small_gym_pixels_shift0", "no shift"),
    ("student_pusht_gym_shacchosen_small_gym_pixels_blur", "shift 2, blur up to 1 px"),
    ("student_pusht_gym_shacchosen_small_gym_pixels_edge", "shift 2, edge jitter 0.5"),
    ("student_pusht_gym_shacchosen_small_gym_pixels_colour", "shift 2, colour noise 0.2"),
)
SELECT_DIR = "gym_pusht_select"  # gym-pusht's episodes 7000-7199, which no reported number uses


def study_rows(root=".", variants=VARIANTS, eval_dir: str = EVAL_DIR) -> list:
    """One dict per variant of ``variants`` whose student is stored: name, variant, labels, round-0
    and last-round training loss, LogPush test success, gym-pusht success [95% CI] and episodes
    (from ``eval_dir``; None where not evaluated), training wall s."""
    rows = []
    for name, variant in variants:
        folder = Path(root) / "models" / name
        if not (folder / "run.json").is_file():
            continue
        run = json.loads((folder / "run.json").read_text())
        rounds = [h for h in run["history"] if h["round"] != "polish"]
        evaluation = folder / eval_dir / "summary.json"
        gym = json.loads(evaluation.read_text()) if evaluation.is_file() else {}
        rows.append({"name": name, "variant": variant, "labels": run["samples"], "loss_teacher_states": rounds[0]["loss"],
                     "loss_last": run["history"][-1]["loss"], "test_success": run.get("test_success"),
                     "gym_success": gym.get("success_rate"), "gym_ci": gym.get("success_ci"),
                     "gym_episodes": gym.get("episodes"), "wall_s": run["wall_time_s"]})
    return rows


def study_table(rows, first: str = "teacher variant") -> str:
    """The markdown table of ``study_rows`` (``first``: the variants' column)."""
    lines = [f"| {first} | student | labelled states | training loss, teacher's states (round 0) | "
             "loss, last | LogPush test | gym-pusht [95% CI] (episodes) | wall s |",
             "|---|---|---:|---:|---:|---:|---|---:|"]
    for r in rows:
        gym = "-" if r["gym_success"] is None else (
            f"{r['gym_success']:.3f} [{r['gym_ci'][0]:.3f}, {r['gym_ci'][1]:.3f}] ({r['gym_episodes']})")
        test = "-" if r["test_success"] is None else f"{r['test_success']:.2f}"
        lines.append(f"| {r['variant']} | `{r['name']}` | {r['labels']:,} | {r['loss_teacher_states']:.3g} | "
                     f"{r['loss_last']:.3g} | {test} | {gym} | {r['wall_s']:,.0f} |")
    return "\n".join(lines) + "\n"


def study_figure(rows, path, title: str = "One DAgger student, one label budget, {n} teachers") -> Path:
    """Student success in gym-pusht per variant (bars, 95% interval) beside the training loss on
    the teacher's own states (dots, log scale, right axis), ``title`` ({n}: the variants); saved
    at ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..evaluation.figures import save_figure

    fig, ax = plt.subplots(figsize=(8.0, 1.8 + 0.55 * len(rows)))
    y = list(range(len(rows)))[::-1]  # the first variant on top
    success = [r["gym_success"] or 0.0 for r in rows]
    low = [s - (r["gym_ci"] or (s, s))[0] for s, r in zip(success, rows)]
    high = [(r["gym_ci"] or (s, s))[1] - s for s, r in zip(success, rows)]
    ax.barh(y, success, xerr=[low, high], color="#4c78a8", capsize=3, label="student in gym-pusht")
    ax.set(xlim=(0, 1.05), xlabel="student success in gym-pusht", yticks=y)
    ax.set_yticklabels([textwrap.fill(r["variant"], 42) for r in rows], fontsize=7)
    loss = ax.twiny()
    loss.semilogx([r["loss_teacher_states"] for r in rows], y, "o", color="#e45756",
                  label="training loss on the teacher's states")
    loss.set_xlabel("training loss, round 0 (log)", color="#e45756")
    fig.suptitle(title.format(n=len(rows)), fontsize=10)
    handles = [h for a in (ax, loss) for h in a.get_legend_handles_labels()[0]]
    ax.legend(handles, [h.get_label() for h in handles], fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    return save_figure(fig, path, dpi=120)
