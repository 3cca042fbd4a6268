"""Compare exploration strategies over seeds and plot their uncertainty curves.

    python examples/python/compare_and_plot.py --strategies opax,orx,random --seeds 3 \
        --episodes 10 --out figures

Runs in parallel worker processes, logs every run to --out/runs, and draws
uncertainty.png and returns.png from the logs with rfx.plot.
"""

import argparse
from pathlib import Path

import numpy as np

import rfx
import rfx.plot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="pendulum")
    parser.add_argument("--strategies", default="opax,orx,random")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--processes", type=int, default=None)
    parser.add_argument("--out", default="figures")
    parser.add_argument("--quick", action="store_true", help="a tiny planner, for smoke tests")
    args = parser.parse_args()

    out = Path(args.out)
    options = {}
    if args.quick:
        options["mpc"] = {"icem": {"horizon": 5, "population": 20, "elites": 4, "iterations": 1}}
    comparison = rfx.compare(
        env=args.env,
        strategies=args.strategies.split(","),
        seeds=args.seeds,
        processes=args.processes,
        episodes=args.episodes,
        steps=args.steps,
        zero_shot_every=0 if args.quick else 5,
        log_dir=out / "runs",
        **options,
    )
    for strategy, runs in comparison.by_strategy().items():
        final = np.array([r.max_sigma("reference")[-1] for r in runs])
        print(f"{strategy:>8}: final max sigma {final.mean():.4f} ± {final.std():.4f}")
    figure = out / "uncertainty.png"
    rfx.plot.uncertainty(comparison, out=figure)
    print(f"summary: {len(comparison.results)} runs; wrote {figure}")


if __name__ == "__main__":
    main()
