"""Learning-curve plots from training runs' ``evaluations.csv`` (validation suite).

    python -m agents.evaluation.curves RUN_OR_SWEEP_DIR [...] --out curves.png
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from .figures import save_figure
from .runs import EVAL_FILE, RUN_FILE

SUCCESS = "success_rate"
Y_LABELS = {SUCCESS: "validation success (coverage >= 0.95)",
            "final_coverage_mean": "validation final coverage, mean"}  # the curves that can be drawn
X_AXES = (("timesteps", "env steps"), ("wall_time_s", "training wall time, s"))  # one row each


def run_label(run: dict) -> str:
    """'ppo 64x64, rho 1e-02 -> 1e-04' or 'sac 256x256, rho 1e-04'."""
    cur = run.get("curriculum")
    rho = f"rho {cur['start']:.0e} -> {cur['end']:.0e}" if cur else f"rho {run['rho']:.0e}"
    hp = run.get("hyperparams") or {}
    net = (hp.get("policy_kwargs") or {}).get("net_arch") or hp.get("hidden")
    net = "x".join(map(str, net)) if isinstance(net, list) and all(isinstance(n, int) for n in net) else None
    return f"{run['algo']}{' ' + net if net else ''}, {rho}"


def read_runs(run_dirs) -> list[list[tuple[dict, list[dict]]]]:
    """Per given directory, its runs as (run.json, evaluations.csv rows): a sweep directory
    (``seed_<k>/`` inside) gives one per seed, a run directory one."""
    from .runs import seed_dirs

    groups = []
    for d in map(Path, run_dirs):
        groups.append([(json.loads((r / RUN_FILE).read_text()), list(csv.DictReader((r / EVAL_FILE).open())))
                       for r in (seed_dirs(d) or [d])])
    return groups


def mean_curve(runs, key: str, x: str = "timesteps") -> tuple[list[float], list[float]]:
    """The means over ``runs`` of ``x`` and of ``key`` at each evaluation all of them reached."""
    n = min(len(rows) for _, rows in runs)
    return tuple([sum(float(rows[i][k]) for _, rows in runs) / len(runs) for i in range(n)] for k in (x, key))


def plot_learning_curves(run_dirs, path, key: str = SUCCESS) -> Path:
    """One column per preset, rows: validation ``key`` (``Y_LABELS``: success rate or mean
    final coverage) against env steps and against training wall time (s, evaluations
    included).  A sweep directory is drawn as its seeds (thin) and their mean (bold,
    labelled with the number of seeds)."""
    if key not in Y_LABELS:
        raise ValueError(f"unknown curve {key!r}; choose one of {sorted(Y_LABELS)}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = read_runs(run_dirs)
    presets = list(dict.fromkeys(runs[0][0]["preset"] for runs in groups))
    fig, axes = plt.subplots(len(X_AXES), len(presets), figsize=(4.5 * len(presets), 6.5), squeeze=False)
    for index, runs in enumerate(groups):
        first = runs[0][0]
        col, color = presets.index(first["preset"]), f"C{index % 10}"
        label = run_label(first) + (f", {len(runs)} seeds (mean)" if len(runs) > 1 else "")
        for row, (x, name) in enumerate(X_AXES):
            ax = axes[row][col]
            if len(runs) > 1:
                for _, rows in runs:
                    ax.plot([float(r[x]) for r in rows], [float(r[key]) for r in rows], color=color,
                            alpha=0.3, lw=0.8)
            ax.plot(*mean_curve(runs, key, x), color=color, lw=2, marker=".", label=label)
            ax.set_ylabel(Y_LABELS[key])
            ax.set_xlabel(name)
            ax.set_ylim(-0.02, 1.02)
            ax.set_title(f"{first['preset']} ({first['eval_suite']})" if row == 0 else "")
            ax.grid(alpha=0.3)
    for ax in axes[0]:
        ax.legend(fontsize=7)
    return save_figure(fig, path, dpi=110)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="`logpush train` output directories (a sweep: all its seeds)")
    parser.add_argument("--out", required=True, help="PNG path")
    parser.add_argument("--key", default=SUCCESS, choices=sorted(Y_LABELS), help="the validation curve drawn")
    args = parser.parse_args(argv)
    print(plot_learning_curves(args.runs, args.out, args.key))


if __name__ == "__main__":
    main()
