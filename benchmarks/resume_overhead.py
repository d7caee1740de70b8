"""What the resume checkpoints cost at their default interval (after every evaluation, 20
per run), side by side.

    python benchmarks/resume_overhead.py [--shac-steps 200000] [--sb3-steps 20000]

Each learner trains twice in this process, alternating: with its checkpoints, and with
the checkpoint writer replaced by a no-op; both runs evaluate on the same schedule.  The
table gives both wall times, their ratio, and the time spent inside the checkpoint writes
over the run's wall time (the direct share, less noisy than the ratio on a shared machine).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from agents import checkpoints
from agents.rl import resume

LEARNERS = {  # learner -> (env id, budget argument)
    "shac": ("logpush_env/PushT-v0", "shac_steps"),
    "ppo": ("logpush_env/PushBox-v0", "sb3_steps"),
    "sac": ("logpush_env/PushBox-v0", "sb3_steps"),
}


def timed_run(algo: str, env_id: str, steps: int, out: Path, write: bool) -> tuple:
    """(wall s, s inside checkpoint writes) of one run into ``out``."""
    from agents.first_order.train import train as train_first_order
    from agents.rl.train import train as train_sb3

    spent = [0.0]
    save, sb3_save = checkpoints.save, resume.ResumeCheckpoint.save

    def timed(original):
        def run(*args, **kwargs):
            tick = time.perf_counter()
            result = original(*args, **kwargs) if write else None
            spent[0] += time.perf_counter() - tick
            return result
        return run

    checkpoints.save, resume.ResumeCheckpoint.save = timed(save), timed(sb3_save)
    try:
        start = time.perf_counter()
        if algo == "shac":
            train_first_order(algo, env_id, steps, out, progress=False, n_eval_tasks=16)
        else:
            train_sb3(algo, env_id, steps, out, progress=False, n_eval_tasks=16)
        wall = time.perf_counter() - start
    finally:
        checkpoints.save, resume.ResumeCheckpoint.save = save, sb3_save
    return wall, spent[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shac-steps", type=int, default=200_000)
    parser.add_argument("--sb3-steps", type=int, default=20_000)
    parser.add_argument("--learners", nargs="+", default=list(LEARNERS), choices=list(LEARNERS))
    args = parser.parse_args()
    print("| learner | env | steps | wall with checkpoints (s) | wall without (s) | ratio | in checkpoint writes |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for algo in args.learners:
            env_id, budget = LEARNERS[algo]
            steps = getattr(args, budget)
            timed_run(algo, env_id, steps // 10, Path(tmp) / f"{algo}_warm", True)  # compiles out of the timing
            off, _ = timed_run(algo, env_id, steps, Path(tmp) / f"{algo}_off", False)
            on, spent = timed_run(algo, env_id, steps, Path(tmp) / f"{algo}_on", True)
            print(f"| {algo} | {env_id} | {steps} | {on:.1f} | {off:.1f} | {on / off:.3f} | {100 * spent / on:.2f}% |")


if __name__ == "__main__":
    main()
