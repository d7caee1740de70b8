"""Imitation against the number of demonstrations: BC (and Diffusion Policy) trained on the
first N episodes of one `logpush demos` dataset, each evaluated on the test suite at the
dataset's rho; a table, a CSV and a plot of success (95% bootstrap interval over tasks)
and the Diffusion Policy score against N.

    python benchmarks/imitation_scaling.py --dataset data/pusht --episodes 25 50 100 200 \\
        --algos bc diffusion --hp bc:epochs=150 --out scaling/

Each (algo, N) trains into OUT/<algo>_<N>/ (kept: a later run with the same OUT reuses a
finished model), then OUT/scaling.csv (the rows of earlier runs into OUT kept, but for the
points run again) and OUT/scaling.png of all its rows.
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from agents.evaluation.figures import save_figure
from agents.evaluation.runs import RUN_FILE
from agents.imitation.bc import evaluate_bc, train_bc
from agents.imitation.diffusion import dp_score, evaluate_diffusion, train_diffusion
from agents.rl.hyperparams import parse_overrides

ALGOS = {"bc": (train_bc, evaluate_bc), "diffusion": (train_diffusion, evaluate_diffusion)}
COLUMNS = ("algo", "episodes", "success_rate", "ci_low", "ci_high", "dp_score", "training_s", "planning_s")


def parse_settings(items, algos) -> dict:
    """``["bc:epochs=150", ...]`` -> {"bc": {"epochs": 150}, ...} (values as ``parse_overrides``)."""
    pairs = {algo: [] for algo in algos}
    for item in items:
        algo, sep, pair = item.partition(":")
        if algo not in pairs or not sep:
            raise ValueError(f"--hp takes ALGO:KEY=VALUE with ALGO one of {list(pairs)}, got {item!r}")
        pairs[algo].append(pair)
    return {algo: parse_overrides(p) for algo, p in pairs.items()}


def run_point(algo: str, dataset, episodes: int, out: Path, n_tasks, settings: dict) -> dict:
    """Train (unless OUT holds a finished run) and evaluate one (algo, episodes) point."""
    train, evaluate = ALGOS[algo]
    model = out / f"{algo}_{episodes}"
    if not (model / RUN_FILE).is_file():
        train(dataset, model, episodes=episodes, **settings)
    run = json.loads((model / RUN_FILE).read_text())
    result = evaluate(model, n_tasks, None, True)
    return dict(algo=algo, episodes=episodes, success_rate=result["success_rate"],
                ci_low=result["success_rate_ci95"][0], ci_high=result["success_rate_ci95"][1],
                dp_score=dp_score(result["rows"]), training_s=run["wall_time_s"],
                planning_s=run["dataset_planning_time_s"])


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for k, algo in enumerate(dict.fromkeys(r["algo"] for r in rows)):
        sel = sorted((r for r in rows if r["algo"] == algo), key=lambda r: r["episodes"])
        n = [r["episodes"] for r in sel]
        y = [r["success_rate"] for r in sel]
        err = [[r["success_rate"] - r["ci_low"] for r in sel], [r["ci_high"] - r["success_rate"] for r in sel]]
        axes[0].errorbar(n, y, yerr=err, marker="o", capsize=3, color=f"C{k}", label=algo)
        axes[1].plot(n, [r["dp_score"] for r in sel], marker="o", color=f"C{k}", label=algo)
    axes[0].set(ylabel="test success (coverage >= 0.95), 95% CI", ylim=(-0.02, 1.02))
    axes[1].set(ylabel="Diffusion Policy score", ylim=(-0.02, 1.02))
    for ax in axes:
        ax.set(xscale="log", xlabel="demonstrations")
        ax.set_xticks(sorted({r["episodes"] for r in rows}), [str(e) for e in sorted({r["episodes"] for r in rows})])
        ax.minorticks_off()
        ax.grid(alpha=0.3)
        ax.legend()
    return save_figure(fig, path)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", required=True, help="a `logpush demos` output directory or its demos.zarr")
    parser.add_argument("--episodes", type=int, nargs="+", default=[25, 50, 100, 200])
    parser.add_argument("--algos", nargs="+", default=["bc"], choices=sorted(ALGOS))
    parser.add_argument("--hp", action="append", default=[], metavar="ALGO:KEY=VALUE", help="a training setting")
    parser.add_argument("--tasks", type=int, default=None, help="test tasks (all 100)")
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    try:
        settings = parse_settings(args.hp, args.algos)
    except ValueError as exc:
        parser.error(str(exc))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [run_point(algo, args.dataset, n, out, args.tasks, settings[algo]) for algo in args.algos
            for n in args.episodes]
    if (out / "scaling.csv").is_file():
        done = {(r["algo"], r["episodes"]) for r in rows}
        with (out / "scaling.csv").open(newline="") as f:
            earlier = [{k: (v if k == "algo" else int(v) if k == "episodes" else float(v)) for k, v in r.items()}
                       for r in csv.DictReader(f)]
        rows = [r for r in earlier if (r["algo"], r["episodes"]) not in done] + rows
    with (out / "scaling.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    plot(rows, out / "scaling.png")
    print("| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS))
    for r in rows:
        print("| " + " | ".join(f"{r[k]:.3g}" if isinstance(r[k], float) else str(r[k]) for k in COLUMNS) + " |")


if __name__ == "__main__":
    main()
