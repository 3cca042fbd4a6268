"""rfx's uncertainty curves beside the published ones, in the reference's own metric: the raw
max over the reference set (θ̇ ∈ [−1, 1]) of Σ_j σ_ep,j in Δs units, the CSVs' `max_sigma`
column (docs/results/paper.md has the published values and where they come from).

    .venv/bin/python scripts/paper_overlay.py \
        --ensemble results/pendulum_ensemble_25ep.csv \
        --gp results/pendulum_gp_200steps_15ep.csv results/pendulum_gp_5ep.csv \
        --out results/paper_overlay.png

The x axis counts episodes of data, as the reference's curves do: its episode 0 is the
untrained model and its episode k the model after k episodes. rfx's CSV episode e is the
model after e + 1 episodes (its first episode is random actions), so it is drawn at e + 1.
When `--before` (default `results/before_any_data.csv`, columns
`model,seed,set,max_sigma,mean_sigma`) exists, its untrained models' `reference` rows are
drawn at 0. Each curve is one strategy of one CSV: the median over the CSV's seeds, with the
seeds' range shaded when there are several.
"""
import argparse
import csv
import statistics
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# The published pendulum curves (10 seeds), raw units; docs/results/paper.md gives the sources.
PUBLISHED = {
    "ensemble": {
        "active": [(0, 0.85), (10, 0.03)],
        "first_episode": (1, 0.47),  # the reference's own OpAX log after its first episode
        "plateau": (10, 25, 0.023, 0.027),
        "random": 0.22,
    },
    "gp": {
        "active": [(0, 3.0), (15, 0.011)],
        "first_episode": None,
        "plateau": None,
        "random": 0.23,
    },
}
COLOURS = {"opax": "C0", "orx": "C1", "mean": "C2", "pets": "C4", "random": "C3", "hucrl": "C5"}
STYLES = ["-", "--", "-.", ":"]


def curves(path, strategies):
    """{strategy: [(episodes of data, median, min, max over seeds)]} of `max_sigma`, reference set."""
    values = defaultdict(lambda: defaultdict(list))
    for r in csv.DictReader(open(path)):
        if r["set"] != "reference" or r.get("max_sigma") in ("", None):
            continue
        if strategies and r["strategy"] not in strategies:
            continue
        values[r["strategy"]][int(r["episode"]) + 1].append(float(r["max_sigma"]))
    return {s: sorted((e, statistics.median(v), min(v), max(v)) for e, v in eps.items())
            for s, eps in values.items()}


def before_any_data(path, model):
    """Seeds' raw max Σσ_ep of the untrained `model` on the reference set, or []."""
    if not path or not Path(path).exists():
        return []
    return [float(r["max_sigma"]) for r in csv.DictReader(open(path))
            if r["model"] == model and r["set"] == "reference"]


def panel(ax, model, paths, strategies, before):
    for i, path in enumerate(paths):
        tag = Path(path).stem
        for s, pts in curves(path, strategies).items():
            x, med, lo, hi = zip(*pts)
            c = COLOURS.get(s, "k")
            ax.plot(x, med, STYLES[i % len(STYLES)], marker="o", ms=3, color=c,
                    label=f"rfx {s} ({tag}, {len(pts)} episodes)")
            if any(a != b for a, b in zip(lo, hi)):
                ax.fill_between(x, lo, hi, color=c, alpha=0.12, lw=0)
    b = before_any_data(before, model)
    if b:
        ax.plot([0] * len(b), b, "D", color="C7", ms=5, label=f"rfx untrained model ({len(b)} seeds)")
    pub = PUBLISHED[model]
    ax.plot(*zip(*pub["active"]), "k*", ms=11, label="published, active methods")
    if pub["first_episode"]:
        ax.plot(*pub["first_episode"], "kX", ms=8, label="reference's OpAX log, after episode 1")
    if pub["plateau"]:
        e0, e1, lo, hi = pub["plateau"]
        ax.fill_between([e0, e1], lo, hi, color="k", alpha=0.2, label="published active plateau")
    ax.axhline(pub["random"], color="C3", ls=":", label="published random")
    ax.set_yscale("log")
    ax.set_xlabel("episodes of data (the reference's episode number)")
    ax.set_ylabel("max Σ_j σ_ep,j on the reference set (raw Δs)")
    ax.set_title(f"pendulum, {model}")
    ax.legend(fontsize=6)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--ensemble", nargs="+", default=[], help="CSVs of ensemble runs")
    p.add_argument("--gp", nargs="+", default=[], help="CSVs of exact-GP runs")
    p.add_argument("--strategies", default="opax,orx,mean,pets,random",
                   help="comma-separated strategies to draw (default: the reward-free ones)")
    p.add_argument("--before", default="results/before_any_data.csv",
                   help="CSV of the untrained models' σ, drawn at episode 0 when it exists")
    p.add_argument("--out", default="results/paper_overlay.png")
    a = p.parse_args()
    strategies = set(a.strategies.split(",")) if a.strategies else set()
    panels = [(m, ps) for m, ps in (("ensemble", a.ensemble), ("gp", a.gp)) if ps]
    if not panels:
        p.error("give --ensemble and/or --gp CSVs")
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 5), squeeze=False)
    for ax, (model, paths) in zip(axes[0], panels):
        panel(ax, model, paths, strategies, a.before)
    fig.tight_layout()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
