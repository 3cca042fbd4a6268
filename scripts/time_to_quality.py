"""The time-to-quality rows of docs/results/paper.md from a `rfx compare` CSV (standard library only).

    python3 scripts/time_to_quality.py results/pendulum_ensemble_25ep.csv [column]

Per run on the reference set: the first episode whose max Σσ_ep is ≤ 0.03 (by default the raw
`max_sigma`, the reference's own metric (docs/results/paper.md); `max_sigma_normalized` gives the
older, per-output normalised reading), with the number of episodes of data behind it (the
CSV's episode e is the model after e + 1 episodes), and, for runs whose last episode meets it
with a swing-up ≥ −380, the seconds of plan + fit over the run plus the last episode's
zero-shot evaluation, and the reference's 940 min (10 episodes × 94 min, docs/results/paper.md)
over them.
"""
import csv
import sys

column = sys.argv[2] if len(sys.argv) > 2 else "max_sigma"
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["set"] == "reference"]
runs = {}
for r in rows:
    runs.setdefault((r["strategy"], r["seed"]), []).append(r)
print(f"criterion: {column} ≤ 0.03 on the reference set and swing-up ≥ −380 at the last episode")
print(f"| run | {column} last ep | swing-up last ep | first ep ≤ 0.03 (episodes of data) | plan + fit | final evaluation | to criterion | reference / rfx |")
print("|---|---|---|---|---|---|---|---|")
for (strategy, seed), rr in runs.items():
    rr.sort(key=lambda r: int(r["episode"]))
    last = rr[-1]
    first = next((int(r["episode"]) for r in rr if float(r[column]) <= 0.03), None)
    first_s = "never" if first is None else f"{first} ({first + 1})"
    met = float(last[column]) <= 0.03 and last["swing-up"] and float(last["swing-up"]) >= -380
    if not met:
        sw = f"{float(last['swing-up']):.1f}" if last["swing-up"] else "–"
        print(f"| {strategy} seed {seed} | {float(last[column]):.4f} | {sw} | {first_s} | | | not met | |")
        continue
    pf = sum(float(r["plan_seconds"]) + float(r["fit_seconds"]) for r in rr)
    ev = float(last["zero_shot_seconds"])
    print(f"| {strategy} seed {seed} | {float(last[column]):.4f} | {float(last['swing-up']):.1f} | {first_s} "
          f"| {pf:.1f} s | {ev:.1f} s | {pf + ev:.1f} s | {940 * 60 / (pf + ev):.0f}× |")
