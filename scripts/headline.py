"""The exploration rows of RESULTS.md's headline table from `rfx compare` CSVs (standard library only).

    python3 scripts/headline.py results/pendulum_ensemble_25ep.csv swing-up

Arguments: the CSV (or several joined by commas, read as one table) and optionally the task
column whose last evaluated return to report. For every strategy at the CSV's last episode, on
the reference set: max Σσ_ep (`max_sigma`, raw Δs units), the mean true error
(`mean_error`, Σ_j |μ_j − Δs_j|) and the coverage of the calibrated intervals (`coverage`),
each as the mean over seeds with the seeds' range; then random's mean over each active
strategy's mean (how many times lower the active strategy is); then the task's last return.

    python3 scripts/headline.py --front

prints RESULTS.md's headline table instead: one row per claim of `FRONT` below, from the
committed CSVs (run it from the repository's root); `--front --check RESULTS.md` exits 1 unless
RESULTS.md holds exactly that table.
"""
import csv
import statistics as st
import sys
from collections import defaultdict


# RESULTS.md's headline rows: (system · model, settings, CSVs, zero-shot task, page#anchor).
FRONT = [
    ("pendulum · ensemble (default preset)", "10 ep × 200 steps", ["results/sample_efficiency/baselines.csv"],
     "swing-up", "docs/results/sample-efficiency.md#every-strategy-on-10-seeds"),
    ("pendulum · exact GP (default preset)", "15 ep × 100 steps", ["results/sample_efficiency/gp-default.csv"],
     "swing-up", "docs/results/sample-efficiency.md#the-exact-gp-with-the-default-preset-against-the-references-gp-curve"),
    ("cart-pole · ensemble (default preset)", "10 ep × 200 steps",
     ["results/sample_efficiency/cartpole-default.csv"], "balance",
     "docs/results/sample-efficiency.md#the-cart-pole-with-the-default-preset"),
    ("pendulum · exact GP (fast preset)", "15 ep × 100 steps", ["results/pendulum_gp_15ep.csv"], "swing-up",
     "docs/results/exploration.md#pendulum-exact-gp-15-episodes-of-100-steps--3-seeds-opax-orx-mean-random"),
    ("pendulum · ensemble (fast preset)", "25 ep × 200 steps", ["results/pendulum_ensemble_25ep.csv"], "swing-up",
     "docs/results/exploration.md#pendulum-ensemble-25-episodes--3-seeds-every-strategy"),
    ("pendulum · sparse GP, M = 200", "15 ep × 200 steps", ["results/pendulum_sparse_gp_15ep.csv"], "swing-up",
     "docs/results/sparse-gp.md#pendulum-sparse-gp-with-a-fixed-m-15-episodes-of-200-steps--3-seeds-opax-orx-mean-random"),
    ("pendulum · adaptive sparse GP", "15 ep × 200 steps",
     ["results/pendulum_sparse_gp_adaptive_15ep.csv", "results/pendulum_sparse_gp_adaptive_15ep_orx.csv",
      "results/pendulum_sparse_gp_adaptive_15ep_random.csv"], None,
     "docs/results/sparse-gp.md#pendulum-adaptive-sparse-gp-against-the-exact-gp"),
    ("cart-pole · ensemble (fast preset)", "10 ep × 200 steps", ["results/cartpole_ensemble_10ep.csv"], "balance",
     "docs/results/exploration.md#cart-pole-ensemble-10-episodes--3-seeds-opax-orx-mean-pets-random"),
]


def g(x, d=2):
    """x to d significant digits, Unicode minus."""
    return f"{x:#.{d}g}".rstrip(".").replace("-", "−") if abs(x) < 1000 else f"{x:.0f}".replace("-", "−")


def front():
    print("| system · model | episodes × seeds | max Σσ_ep: active (random ÷ active) · random "
          "| mean true error: active (random ÷ active) · random | zero-shot, last: active · random "
          "| coverage (reference set, every seed) | CSV · page |")
    print("|---|---|---|---|---|---|---|")
    for name, settings, files, task, page in FRONT:
        rows = [r for f in files for r in csv.DictReader(open(f)) if r["set"] == "reference"]
        last = max(int(r["episode"]) for r in rows)
        fin = [r for r in rows if int(r["episode"]) == last]
        strategies = list(dict.fromkeys(r["strategy"] for r in fin))
        seeds = {s: len({r["seed"] for r in fin if r["strategy"] == s}) for s in strategies}

        def mean(s, col):
            v = [float(r[col]) for r in fin if r["strategy"] == s]
            return sum(v) / len(v)

        active = [s for s in strategies if s != "random"]

        def cell(col, d=2):
            rnd = mean("random", col)
            parts = [f"{s} {g(mean(s, col), d)} ({rnd / mean(s, col):.0f}×)" if rnd / mean(s, col) >= 10
                     else f"{s} {g(mean(s, col), d)} ({rnd / mean(s, col):.1f}×)" for s in active]
            return ", ".join(parts) + f" · random {g(rnd, d)}"

        if task:
            ret = {}
            for r in sorted(rows, key=lambda r: int(r["episode"])):
                if r.get(task) not in ("", None):
                    ret.setdefault(r["strategy"], {})[r["seed"]] = float(r[task])
            m = {s: sum(v.values()) / len(v) for s, v in ret.items()}
            a = [m[s] for s in active]
            r1 = lambda x: f"{x:.1f}".replace("-", "−")  # noqa: E731
            zs = f"{task} {r1(min(a))} … {r1(max(a))} · random {r1(m['random'])}" if len(a) > 1 \
                else f"{task} {r1(a[0])} · random {r1(m['random'])}"
        else:
            zs = "not run"
        cov_a = [float(r["coverage"]) for r in fin if r["strategy"] != "random"]
        cov_r = [float(r["coverage"]) for r in fin if r["strategy"] == "random"]
        cov = f"{min(cov_a):.2f}–{max(cov_a):.2f} · random {min(cov_r):.2f}–{max(cov_r):.2f}" \
            if len(cov_r) > 1 else f"{min(cov_a):.2f}–{max(cov_a):.2f} · random {cov_r[0]:.2f}"
        n = sorted(set(seeds.values()))
        csvs = ", ".join(f"[{f.split('/')[-1]}]({f})" for f in files)
        print(f"| {name} | {settings} × {'/'.join(map(str, n))} | {cell('max_sigma')} | "
              f"{cell('mean_error')} | {zs} | {cov} | {csvs} · [page]({page}) |")


if len(sys.argv) > 1 and sys.argv[1] == "--front":
    if len(sys.argv) > 3 and sys.argv[2] == "--check":  # --front --check RESULTS.md
        import contextlib
        import io

        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            front()
        ok = out.getvalue() in open(sys.argv[3]).read()
        print(f"headline table {'matches' if ok else 'differs from'} {sys.argv[3]}")
        sys.exit(0 if ok else 1)
    front()
    sys.exit()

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
