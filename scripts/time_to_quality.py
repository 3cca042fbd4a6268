"""The time-to-quality rows of RESULTS.md from a `rfx compare` CSV (standard library only).

    python3 scripts/time_to_quality.py results/pendulum_ensemble_25ep.csv

Per run on the reference set: the first episode whose max σ in the reference's units
(`max_sigma_normalized`) is ≤ 0.03, and, for runs whose last episode meets it with a swing-up
≥ −380, the seconds of plan + fit over the run plus the last episode's zero-shot evaluation,
and the reference's 940 min (10 episodes × 94 min, REFERENCE.md §6) over them.
"""
import csv, sys

rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["set"] == "reference"]
runs = {}
for r in rows:
    runs.setdefault((r["strategy"], r["seed"]), []).append(r)
print("| run | max σ (ref. units) last ep | swing-up last ep | first ep ≤ 0.03 | plan + fit | final evaluation | to criterion | reference / rfx |")
print("|---|---|---|---|---|---|---|---|")
for (strategy, seed), rr in runs.items():
    rr.sort(key=lambda r: int(r["episode"]))
    last = rr[-1]
    first = next((r["episode"] for r in rr if float(r["max_sigma_normalized"]) <= 0.03), "never")
    met = float(last["max_sigma_normalized"]) <= 0.03 and last["swing-up"] and float(last["swing-up"]) >= -380
    if not met:
        continue
    pf = sum(float(r["plan_seconds"]) + float(r["fit_seconds"]) for r in rr)
    ev = float(last["zero_shot_seconds"])
    print(f"| {strategy} seed {seed} | {float(last['max_sigma_normalized']):.4f} | {float(last['swing-up']):.1f} | {first} "
          f"| {pf:.1f} s | {ev:.1f} s | {pf + ev:.1f} s | {940 * 60 / (pf + ev):.0f}× |")
