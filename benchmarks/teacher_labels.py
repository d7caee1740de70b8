"""How learnable each teacher's labels are (``agents.teaching.label_study``): on one set of states
from the reference SHAC teacher's rollouts on ``pusht_gym``, each teacher's label change under a
1 mm translation of the scene, and the DAgger student's fit of its labels (train, held out).

    python benchmarks/teacher_labels.py [--states 1024] [--teachers shac ilqr mppi ...]
                                        [--csv docs/imitation_teacher/labels.csv] [--closed-loop 16]

The iLQR teachers label as the teacher study's (``--planner-option replan_every=1
--planner-option warm_start=False``, the precision cost w_position = w_angle = 30): every label a
fresh plan's first action from the first plan's starts.  The MPPI teachers label with 20
(``mppi_60``: 60) iterations from the heuristic push and one key for every state (common
random numbers: the label is a function of the state, smoothed by the sampling).
``--closed-loop N`` runs each teacher itself on N of the tasks (its own success: a student
cannot do better).  ``--csv`` writes the rows that ``logpush report`` tabulates
(docs/imitation.md), replacing earlier rows of the same teachers.
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import jax
import numpy as np
import torch

import logpush_env  # noqa: F401  (registers the ids)
from agents.models import load_agent
from agents.teaching import label_study as L
from logpush_env import functional as F
from logpush_env.params import preset as preset_params

REFERENCE = "models/pusht_gym_shac_16M_margin_hard/seed_0"  # the stored students' teacher
STATE_SEEDS = range(3000000, 3000064)  # pusht_gym's demos split: the teacher study's round-0 tasks
PRECISION = {"w_position": 30, "w_angle": 30}
TEACHERS = {  # name: (what it is, iLQR options or None for the SHAC actor, smoothing (m, sigma m) or None)
    "shac": ("SHAC actor (reference)", None, None),
    "ilqr": ("iLQR, state-determined (the study's teacher)", {}, None),
    "ilqr_iterations": ("iLQR, 4x the iterations (10 per round, 40 final)", {"iterations": 10, "final_iterations": 40}, None),
    "ilqr_control": ("iLQR, control weight 1 (10x)", {"w_control": 1.0}, None),
    "ilqr_rho1e-4": ("iLQR, plans at rho 1e-4", {"final_rho": 1e-4}, None),
    "ilqr_smoothed": ("iLQR, averaged over 8 translations of 1 mm", {}, (8, 1e-3)),
}
MPPI_TEACHERS = {  # name: (what it is, MPPIExpert options); every label iterations from the heuristic push
    "mppi": ("MPPI, state-determined, common random numbers", {}),
    "mppi_smooth": ("MPPI, as above, temperature 1, no elite, 256 samples",
                    {"temperature": 1.0, "keep_elite": False, "samples": 256}),
    "mppi_60": ("MPPI, state-determined, 60 iterations", {"iterations": 60}),
}
MPPI_ITERATIONS = 20  # unless a teacher says otherwise: what the MPPI controller gives its first plan
FIELDS = ("teacher", "what", "states", "sensitivity_median", "sensitivity_mean", "fit_train", "fit_held_out",
          "saturated", "wall_s")


def label_function(name: str, shac):
    """The label function (configurations (n, nq), goals (n, 3)) -> actions (n, 2) of ``name``."""
    from planners.expert import ILQRExpert

    if name in MPPI_TEACHERS:
        return mppi_labels(MPPI_TEACHERS[name][1])
    _, options, smoothing = TEACHERS[name]
    if options is None:
        return lambda q, goals: np.asarray(shac.act(observe(q, goals)), float).reshape(len(q), 2)
    expert = ILQRExpert("pusht_gym", replan_every=1, warm_start=False, **PRECISION, **options)

    def plans(q, goals, batch: int = 64):
        out = []
        for k in range(0, len(q), batch):
            expert.reset()  # fresh plans: the label depends on the state alone
            out.append(expert.act_on_states(q[k : k + batch], goals[k : k + batch]))
        return np.concatenate(out)

    return L.smoothed(plans, *smoothing) if smoothing else plans


def mppi_labels(changes: dict, batch: int = 64):
    """MPPI's state-determined labels (``planners.expert.MPPIExpert``: ``MPPI_ITERATIONS``
    iterations from the heuristic push unless ``changes`` says, one key for every state),
    ``batch`` states a call."""
    from planners.expert import MPPIExpert

    expert = MPPIExpert("pusht_gym", **{"iterations": MPPI_ITERATIONS, **PRECISION, **changes})
    return lambda q, goals: np.concatenate([expert.act_on_states(q[k : k + batch], goals[k : k + batch])
                                            for k in range(0, len(q), batch)])


class LabelTeacher:
    """A label function as a batched teacher (``agents.teaching.teacher.rollout_batch``)."""

    def __init__(self, label):
        self.act_on_states = label

    def reset(self) -> None:
        pass


def closed_loop(label, tasks: int) -> tuple:
    """The teacher itself on the first ``tasks`` of ``STATE_SEEDS`` (300 steps at the preset's
    rho, every action its label): (episodes solved, seconds)."""
    from agents.teaching.teacher import rollout_batch

    start = time.perf_counter()
    episodes, _ = rollout_batch(LabelTeacher(label), "pusht_gym", list(STATE_SEEDS)[:tasks], PARAMS.rho, 300)
    return sum(success for *_, success in episodes), time.perf_counter() - start


PARAMS = preset_params("pusht_gym")
_OBSERVE = jax.jit(jax.vmap(lambda q, g: F.observe(PARAMS, F.Config(), F.reset_state(PARAMS, q, g))))


def observe(q, goals) -> np.ndarray:
    """pusht_gym's state observations (n, n_obs) of configurations ``q`` with ``goals``."""
    return np.asarray(_OBSERVE(np.asarray(q, float), np.asarray(goals, float)), np.float32)


def store(path, rows) -> None:
    """Write ``rows`` to the CSV at ``path``, keeping the rows of other teachers."""
    path = Path(path)
    kept = []
    if path.is_file():
        with path.open(newline="") as f:
            kept = [r for r in csv.DictReader(f) if r["teacher"] not in {x["teacher"] for x in rows}]
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        writer.writeheader()
        writer.writerows(kept + [{k: r[k] for k in FIELDS} for r in rows])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--states", type=int, default=1024)
    parser.add_argument("--teachers", nargs="+", default=list(TEACHERS), choices=list(TEACHERS) + list(MPPI_TEACHERS))
    parser.add_argument("--csv", default=None, help="write the rows to this CSV")
    parser.add_argument("--closed-loop", type=int, default=0, metavar="N",
                        help="also run each teacher itself on the first N of the states' tasks (its success)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    shac = load_agent(REFERENCE, "chosen")
    q, goals = L.teacher_states(shac, STATE_SEEDS, args.states)
    print(f"{len(q)} states from {REFERENCE}'s rollouts on {len(STATE_SEEDS)} pusht_gym tasks")
    print(f"{'teacher':16s} {'change per 1 mm: median':>24s} {'mean':>6s} {'fit: train':>11s} {'held out':>9s} "
          f"{'saturated':>10s} {'s':>6s}")
    rows = []
    for name in args.teachers:
        what, label = {**TEACHERS, **MPPI_TEACHERS}[name][0], label_function(name, shac)
        row = {"what": what, **L.label_row(name, label, q, goals, observe)}
        rows.append(row)
        print(f"{name:16s} {row['sensitivity_median']:24.4f} {row['sensitivity_mean']:6.3f} {row['fit_train']:11.4f} "
              f"{row['fit_held_out']:9.4f} {row['saturated']:10.2f} {row['wall_s']:6.0f}", flush=True)
        if args.closed_loop:
            solved, seconds = closed_loop(label, args.closed_loop)
            print(f"{name:16s} closed loop: {solved} of {args.closed_loop} tasks solved in 300 steps ({seconds:.0f} s)",
                  flush=True)
    if args.csv:
        store(args.csv, rows)
        print(f"wrote {args.csv}")


if __name__ == "__main__":
    main()
