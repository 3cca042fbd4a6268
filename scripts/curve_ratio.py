"""Two `rfx compare` CSVs of the same runs on different models, episode by episode (standard
library only): per strategy and seed, the ratio of `a`'s max σ and mean error to `b`'s on one
evaluation set, and the ratio of `b`'s time per episode (plan + fit) to `a`'s.

    python3 scripts/curve_ratio.py results/pendulum_sparse_gp_adaptive_15ep.csv \
        results/pendulum_gp_200steps_15ep.csv reference
"""
import csv
import sys
from collections import defaultdict


def load(path, wanted):
    runs = defaultdict(dict)
    for r in csv.DictReader(open(path)):
        if r["set"] == wanted:
            runs[(r["strategy"], int(r["seed"]))][int(r["episode"])] = r
    return runs


def seconds(r):
    return float(r["plan_seconds"]) + float(r["fit_seconds"])


a_path, b_path = sys.argv[1], sys.argv[2]
wanted = sys.argv[3] if len(sys.argv) > 3 else "reference"
a, b = load(a_path, wanted), load(b_path, wanted)
print(f"a = {a_path}\nb = {b_path}\nset '{wanted}'; ratios a/b (σ, error) and b/a (time)\n")
print("| strategy | seed | episode | max σ a | max σ b | σ a/b | error a | error b | error a/b | s a | s b | speed-up b/a |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
worst = defaultdict(lambda: [0.0, 0.0])
for key in sorted(set(a) & set(b)):
    for e in sorted(set(a[key]) & set(b[key])):
        ra, rb = a[key][e], b[key][e]
        sa, sb = float(ra["max_sigma"]), float(rb["max_sigma"])
        ea, eb = float(ra["mean_error"]), float(rb["mean_error"])
        ta, tb = seconds(ra), seconds(rb)
        s_ratio, e_ratio = sa / sb, ea / eb
        # Within 2× either way: the larger of the ratio and its inverse.
        w = worst[key]
        w[0], w[1] = max(w[0], s_ratio, 1 / s_ratio), max(w[1], e_ratio, 1 / e_ratio)
        print(f"| {key[0]} | {key[1]} | {e} | {sa:.4f} | {sb:.4f} | {s_ratio:.2f} | {ea:.4f} | "
              f"{eb:.4f} | {e_ratio:.2f} | {ta:.1f} | {tb:.1f} | {tb / ta:.1f} |")
print()
for key, (s, e) in sorted(worst.items()):
    print(f"{key[0]} seed {key[1]}: largest factor between the curves: σ {s:.2f}×, error {e:.2f}×")
