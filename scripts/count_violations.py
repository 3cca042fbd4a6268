"""Per run log, the steps of each episode whose observation leaves |s[index]| <= limit.

    .venv/bin/python scripts/count_violations.py runs/*.mcap --index 0 --limit 2.0

Counts from the logged trajectories, so runs without a safety config can be compared with
runs that had one (whose episode lines already report `violations`).
"""

import argparse

import numpy as np

import rfx.logs


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("logs", nargs="+")
    parser.add_argument("--index", type=int, default=0)
    parser.add_argument("--limit", type=float, default=2.0)
    args = parser.parse_args()
    for path in args.logs:
        run = rfx.logs.load(path)
        t = run.arrays("/trajectory")
        x = t["next_observation"][:, args.index]
        episodes = t["episode"]
        counts = [int((np.abs(x[episodes == e]) > args.limit).sum()) for e in np.unique(episodes)]
        print(f"{run.strategy:>8} seed {run.seed}: {counts}  (total after episode 0: {sum(counts[1:])})")


if __name__ == "__main__":
    main()
