"""Learning-curve plots from training runs' ``evaluations.csv`` (validation suite).

    python -m agents.plots RUN_DIR [RUN_DIR ...] --out curves.png
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from .callbacks import EVAL_FILE
from .policy import RUN_FILE

PANELS = (("success_rate", "success rate (coverage >= 0.95)", (-0.02, 1.02)),
          ("final_pos_error_mean_m", "final position error (mean), m", (0.0, None)))


def run_label(run: dict) -> str:
    """'ppo, rho 1e-02 -> 1e-04' or 'sac, rho 1e-04'."""
    cur = run.get("curriculum")
    rho = f"rho {cur['start']:.0e} -> {cur['end']:.0e}" if cur else f"rho {run['rho']:.0e}"
    return f"{run['algo']}, {rho}"


def plot_learning_curves(run_dirs, path) -> Path:
    """One column per preset, rows: validation success rate and final position error against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = []
    for d in map(Path, run_dirs):
        rows = list(csv.DictReader((d / EVAL_FILE).open()))
        runs.append((json.loads((d / RUN_FILE).read_text()), rows))
    presets = list(dict.fromkeys(run["preset"] for run, _ in runs))
    fig, axes = plt.subplots(len(PANELS), len(presets), figsize=(4.5 * len(presets), 6.5), squeeze=False)
    for run, rows in runs:
        col = presets.index(run["preset"])
        steps = [int(r["timesteps"]) for r in rows]
        for row, (key, label, ylim) in enumerate(PANELS):
            ax = axes[row][col]
            ax.plot(steps, [float(r[key]) for r in rows], label=run_label(run), marker=".")
            ax.set_ylabel(label)
            ax.set_xlabel("env steps")
            ax.set_ylim(*ylim)
            ax.set_title(f"{run['preset']} ({run['eval_suite']})" if row == 0 else "")
            ax.grid(alpha=0.3)
    for ax in axes[0]:
        ax.legend(fontsize=7)
    return save_figure(fig, path, dpi=110)


def save_figure(fig, path, dpi: int = 110) -> Path:
    """Lay out ``fig``, write it to ``path`` (parent folders made; the format from the
    suffix), close it and return the path."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="`logpush train` output directories")
    parser.add_argument("--out", required=True, help="PNG path")
    args = parser.parse_args(argv)
    print(plot_learning_curves(args.runs, args.out))


if __name__ == "__main__":
    main()
