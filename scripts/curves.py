"""Per-run curves from a `rfx compare` CSV (standard library only): for one evaluation set,
one row per strategy and seed with max σ, mean error against the truth and coverage per
episode.

    python3 scripts/curves.py results/pendulum_gp_5ep.csv reference
"""
import csv
import sys
from collections import defaultdict

path = sys.argv[1]
wanted = sys.argv[2] if len(sys.argv) > 2 else "reference"
runs = defaultdict(list)
for r in csv.DictReader(open(path)):
    if r["set"] == wanted:
        runs[(r["strategy"], int(r["seed"]))].append(r)
episodes = max(int(r["episode"]) for rs in runs.values() for r in rs) + 1
head = " | ".join(f"ep {e}" for e in range(episodes))
for metric, label in (("max_sigma", "max σ"), ("mean_error", "mean error"), ("coverage", "coverage")):
    print(f"\n{label} on '{wanted}'\n")
    print(f"| strategy | seed | {head} |")
    print("|---|---|" + "---|" * episodes)
    for (strategy, seed), rs in sorted(runs.items()):
        values = {int(r["episode"]): r[metric] for r in rs}
        cells = []
        for e in range(episodes):
            v = values.get(e, "")
            cells.append(f"{float(v):.4f}" if v not in ("", None) else "–")
        print(f"| {strategy} | {seed} | " + " | ".join(cells) + " |")
