"""Training callbacks: a tqdm progress bar and periodic evaluation on a seeded suite."""
from __future__ import annotations

import csv
import time
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from ..evaluation.evaluate import run_suite, summarize
from ..evaluation.runs import BEST_DIR, EVAL_FILE, EVAL_KEYS
from ..evaluation.suites import Suite
from .policy import MODEL_FILE, NORMALIZER_FILE, SB3Agent


class ProgressBar(BaseCallback):
    """A tqdm bar over env steps, showing the last evaluation's success rate."""

    def __init__(self, total_timesteps: int):
        super().__init__()
        self.total = int(total_timesteps)
        self.bar = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, unit="step", unit_scale=True,
                        dynamic_ncols=True)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


class SuiteEvalCallback(BaseCallback):
    """Every ``eval_freq`` env steps (and at the end), run the deterministic policy on
    ``suite`` at ``rho`` (observations of type ``obs_type``); log ``eval/*`` to the logger, append a line to
    ``out/evaluations.csv`` and keep the best model in ``out/best/``.  ``resumed``: a resumed
    run's checkpoint (its history, best score, last evaluation and wall time so far)."""

    def __init__(self, suite: Suite, rho, eval_freq: int, out, progress_bar: ProgressBar | None = None,
                 obs_type: str = "state", resumed: dict | None = None):
        super().__init__()
        self.obs_type = obs_type
        self.suite, self.rho, self.eval_freq = suite, rho, int(eval_freq)
        self.out = Path(out)
        self.progress_bar = progress_bar
        resumed = resumed or {}
        self.last_eval, self.best = resumed.get("last_eval", 0), resumed.get("best")
        self.history: list[dict] = list(resumed.get("history", []))
        self.before = resumed.get("wall_time_s", 0.0)
        self.start = time.perf_counter()

    def elapsed(self) -> float:
        """Training wall time (s) since this callback's training started."""
        return time.perf_counter() - self.start

    def _on_training_start(self) -> None:
        self.start = time.perf_counter()
        with (self.out / EVAL_FILE).open("w", newline="") as f:  # a resumed run: the evaluations before the kill
            csv.writer(f).writerows([EVAL_KEYS, *([r[k] for k in EVAL_KEYS] for r in self.history)])

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last_eval >= self.eval_freq:
            self.evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps > self.last_eval:
            self.evaluate()

    def evaluate(self) -> dict:
        self.last_eval = self.num_timesteps
        normalizer = self.model.get_vec_normalize_env()
        agent = SB3Agent(self.model, normalizer, obs_type=self.obs_type)
        summary = summarize(run_suite(agent, self.suite, rho=self.rho))
        record = {"timesteps": self.num_timesteps, "wall_time_s": self.before + self.elapsed(),
                  "train_rho": self.training_env.get_attr("rho")[0], **summary}
        self.history.append(record)
        with (self.out / EVAL_FILE).open("a", newline="") as f:
            csv.writer(f).writerow([record[k] for k in EVAL_KEYS])
        for key in ("success_rate", "final_coverage_mean", "final_pos_error_mean_m", "return_mean"):
            self.logger.record(f"eval/{key}", summary[key])
        score = (summary["success_rate"], summary["final_coverage_mean"])
        if self.best is None or score > self.best:
            self.best = score
            best = self.out / BEST_DIR
            best.mkdir(parents=True, exist_ok=True)
            self.model.save(best / MODEL_FILE)
            if normalizer is not None:
                normalizer.save(str(best / NORMALIZER_FILE))
        if self.progress_bar is not None and self.progress_bar.bar is not None:
            self.progress_bar.bar.set_postfix(success=f"{summary['success_rate']:.2f}", rho=f"{record['train_rho']:.1e}")
        return record
