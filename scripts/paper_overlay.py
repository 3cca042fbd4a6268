"""rfx's uncertainty curves beside the published ones (REFERENCE.md §6), in the reference's
units: max over the reference set of Σ_j σ_ep,j / std_j (std_j: output j's training targets),
the CSVs' `max_sigma_normalized` column; rfx's raw max Σσ_ep dashed beside it.

    .venv/bin/python scripts/paper_overlay.py --ensemble results/pendulum_ensemble_opax_25ep_ttq.csv \
        results/pendulum_ensemble_random_25ep.csv --gp results/pendulum_gp_5ep.csv \
        --out results/paper_overlay.png

Each CSV is `rfx explore --out X.csv` or `rfx compare --out X.csv`; curves are per strategy,
the median over the seeds the files hold.
"""
import argparse
import csv
import statistics
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# REFERENCE.md §6, pendulum, 10 seeds: (episode, value) points and plateaus.
PUBLISHED = {
    "ensemble": {
        "active": [(0, 0.85), (10, 0.03)],
        "plateau": (10, 25, 0.023, 0.027),
        "random": 0.22,
    },
    "gp": {
        "active": [(0, 3.0), (15, 0.011)],
        "plateau": None,
        "random": 0.23,
    },
}


def curves(paths, column):
    """{strategy: [(episode, median over seeds)]} on the reference set."""
    values = defaultdict(lambda: defaultdict(list))
    for path in paths:
        for r in csv.DictReader(open(path)):
            if r["set"] != "reference" or r.get(column) in ("", None):
                continue
            values[r["strategy"]][int(r["episode"])].append(float(r[column]))
    return {s: sorted((e, statistics.median(v)) for e, v in eps.items())
            for s, eps in values.items()}


def panel(ax, model, paths):
    colours = {"opax": "C0", "orx": "C1", "mean": "C2", "pets": "C4", "random": "C3"}
    for s, pts in curves(paths, "max_sigma_normalized").items():
        ax.plot(*zip(*pts), "-o", ms=3, color=colours.get(s, "k"), label=f"rfx {s} (ref. units)")
    for s, pts in curves(paths, "max_sigma").items():
        ax.plot(*zip(*pts), "--", lw=1, color=colours.get(s, "k"), alpha=0.6,
                label=f"rfx {s} (raw Δs)")
    pub = PUBLISHED[model]
    ax.plot(*zip(*pub["active"]), "k*", ms=11, label="published, active methods")
    if pub["plateau"]:
        e0, e1, lo, hi = pub["plateau"]
        ax.fill_between([e0, e1], lo, hi, color="k", alpha=0.2, label="published plateau")
    ax.axhline(pub["random"], color="C3", ls=":", label="published random")
    ax.set_yscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel("max Σσ_ep on the reference set")
    ax.set_title(f"pendulum, {model}")
    ax.legend(fontsize=7)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--ensemble", nargs="+", default=[], help="CSVs of ensemble runs")
    p.add_argument("--gp", nargs="+", default=[], help="CSVs of exact-GP runs")
    p.add_argument("--out", default="results/paper_overlay.png")
    a = p.parse_args()
    panels = [(m, ps) for m, ps in (("ensemble", a.ensemble), ("gp", a.gp)) if ps]
    if not panels:
        p.error("give --ensemble and/or --gp CSVs")
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4.5), squeeze=False)
    for ax, (model, paths) in zip(axes[0], panels):
        panel(ax, model, paths)
    fig.tight_layout()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
