"""The exploration rows of RESULTS.md's headline table from `rfx compare` CSVs (standard library only).

    python3 scripts/headline.py results/pendulum_ensemble_25ep.csv swing-up

Arguments: the CSV (or several joined by commas, read as one table) and optionally the task
column whose last evaluated return to report. For every strategy at the CSV's last episode, on
the reference set: max Σσ_ep (`max_sigma`, raw Δs units), the mean true error
(`mean_error`, Σ_j |μ_j − Δs_j|) and the coverage of the calibrated intervals (`coverage`),
each as the mean over seeds with the seeds' range; then random's mean over each active
strategy's mean (how many times lower the active strategy is); then the task's last return.
"""
import csv
import statistics as st
import sys
from collections import defaultdict

rows = [r for f in sys.argv[1].split(",") for r in csv.DictReader(open(f))]
task = sys.argv[2] if len(sys.argv) > 2 else None
last = max(int(r["episode"]) for r in rows)
final = defaultdict(dict)  # strategy -> seed -> row at the last episode, reference set
ret = defaultdict(dict)  # strategy -> seed -> last evaluated task return
for r in sorted(rows, key=lambda r: int(r["episode"])):
    if r["set"] != "reference":
        continue
    if task and r.get(task) not in ("", None):
        ret[r["strategy"]][r["seed"]] = float(r[task])
    if int(r["episode"]) == last:
        final[r["strategy"]][r["seed"]] = r


def stat(s, col):
    v = [float(r[col]) for r in final[s].values() if r.get(col) not in ("", None)]
    return (st.mean(v), min(v), max(v)) if v else None


def fmt(m, d=4):
    if m is None:
        return "–"
    mean, lo, hi = m
    g = f"{{:.{d}g}}"
    out = g.format(mean) if lo == hi else f"{g.format(mean)} ({g.format(lo)} … {g.format(hi)})"
    return out.replace("-", "−")


print(f"last episode {last} (after {last + 1} episodes); reference set; mean over seeds (range)")
head = "| strategy | seeds | max σ | mean error | coverage | random/σ | random/error |"
if task:
    head += f" {task} last |"
print(head)
print("|" + "---|" * (head.count("|") - 1))
rnd_s, rnd_e = (stat("random", "max_sigma"), stat("random", "mean_error")) if "random" in final else (None, None)
for s in list(final):
    sg, er, cv = stat(s, "max_sigma"), stat(s, "mean_error"), stat(s, "coverage")
    rs = f"{rnd_s[0] / sg[0]:.3g}×" if rnd_s and s != "random" else "–"
    re = f"{rnd_e[0] / er[0]:.3g}×" if rnd_e and er and s != "random" else "–"
    line = f"| {s} | {len(final[s])} | {fmt(sg)} | {fmt(er)} | {fmt(cv, 3)} | {rs} | {re} |"
    if task:
        v = list(ret[s].values())
        line += f" {fmt((st.mean(v), min(v), max(v)), 4) if v else '–'} |"
    print(line)
