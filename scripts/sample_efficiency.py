"""The sample-efficiency study: which differences between rfx's preset and the reference
implementation make the reference's episodes worth more, one cell of settings at a time,
and the default preset judged on every strategy, the exact GP and the cart-pole.

    .venv/bin/python scripts/sample_efficiency.py run preset variance --seeds 10-14
    .venv/bin/python scripts/sample_efficiency.py summary     # the table of the results page
    .venv/bin/python scripts/sample_efficiency.py front       # results/sample_efficiency/front.png
    .venv/bin/python scripts/sample_efficiency.py table baselines baselines-hucrl [--set wide]
    .venv/bin/python scripts/sample_efficiency.py coverage baselines

Each cell is a set of overrides of the pendulum's `fast` preset, the default before this
study (`rfx explore --preset fast --print-config` shows every key); the later cells name
`preset = "default"`, and some another system or model (`SYSTEM`). `run` runs each named
cell as an `rfx.sweep` (one engine thread per run, two runs at a time), under
`sweeps/sample_efficiency/<cell>/`, and copies the sweep's table and its spec to
`results/sample_efficiency/<cell>.csv` and `<cell>.sweep.json`; a cell already run resumes
where it stopped. `summary` reads those CSVs and prints, per cell and strategy, the medians
over seeds of the reference set's raw max Σσ_ep and mean true error after each episode, and
the episodes each seed needs to reach the criterion (`CRITERION`; on the pendulum):
- raw max Σσ_ep ≤ 0.03 on the reference set (θ̇ ∈ [−1, 1], the reference's box),
- mean true error ≤ 0.005 there,
- and, at the end of the run, a zero-shot swing-up return ≥ −380.
`table` prints a cell's medians and quartiles over seeds after each episode, `coverage` how
often the planner's interval held the truth per output.

An episode count is the number of episodes of data (CSV episode + 1; the first is random).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import statistics
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "sample_efficiency"
SWEEPS = ROOT / "sweeps" / "sample_efficiency"

SIGMA, ERROR, SWING_UP = 0.03, 0.005, -380.0
# Per system: (max Σσ_ep, mean error, the task, its least return). The cart-pole's σ and
# error are the pendulum's as fractions of what each system's model predicts
# (scripts/criterion_scale.py), its task the balance for the whole 200 steps.
CRITERION = {
    "pendulum": (SIGMA, ERROR, "swing-up", SWING_UP),
    "cartpole": (0.0188, 0.0031, "balance", 200.0),
}

# The reference implementation's ensemble and training (7 × 2×256, softplus std head, AdamW
# 5·10⁻⁴, shared batches, every fit from the same initial weights).
REFERENCE_MODEL = {
    "model.ensemble.members": 7,
    "model.ensemble.hidden": [256, 256],
    "model.ensemble.learning_rate": 5e-4,
    "model.ensemble.bootstrap": "None",
    "model.ensemble.variance": "Softplus",
    "model.ensemble.warm_start": False,
    "model.ensemble.init": "LecunNormal",
}
BIG_PLANNER = {
    "mpc.icem.population": 500,
    "mpc.icem.elites": 50,
    "mpc.icem.iterations": 5,
    "mpc.icem.horizon": 20,
}

# examples/configs/pendulum_gp.toml (100-step episodes, a smaller planner, hyperparameters
# refitted on ≤ 300 points), read from the file; the cells set the model and the episodes.
def flat(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        path = f"{prefix}{key}"
        out.update(flat(value, f"{path}.") if isinstance(value, dict) else {path: value})
    return out


GP = {k: v for k, v in flat(tomllib.loads(
    (ROOT / "examples" / "configs" / "pendulum_gp.toml").read_text())).items()
      if k not in ("episodes", "model.kind")}

# name -> (what it changes, overrides). The preset's own values are in crates/lab/src/preset.rs.
FORECAST = {"holdout_every": 0, "calibration_data": "forecast"}
VARIANCE = {"mpc.reward": "variance"}
LECUN = {"model.ensemble.init": "LecunNormal"}

CELLS: dict[str, tuple[str, dict]] = {
    "preset": ("the preset", {}),
    "variance": ("reward Σσ² in raw units", VARIANCE),
    "all-data": ("every transition trains, α = 1", {"holdout_every": 0}),
    "forecast": ("every transition trains, α fitted on forecasts", FORECAST),
    "beta2": ("β = 2", {"mpc.beta": 2.0}),
    "shared-batches": ("no bootstrap", {"model.ensemble.bootstrap": "None"}),
    "variance-forecast": ("Σσ², α on forecasts", {**VARIANCE, **FORECAST}),
    "variance-forecast-beta2": ("Σσ², α on forecasts, β = 2",
                                {**VARIANCE, **FORECAST, "mpc.beta": 2.0}),
    "lecun": ("LeCun-normal initial weights (the reference's)",
              {"model.ensemble.init": "LecunNormal"}),
    "vf-lecun": ("Σσ², α on forecasts, LeCun-normal weights",
                                {**VARIANCE, **FORECAST, "model.ensemble.init": "LecunNormal"}),
    "default": ("the default preset", {"preset": "default"}),
    "big-planner": ("500 candidates × 5 iterations × horizon 20", BIG_PLANNER),
    "vfl-wide": ("Σσ², α on forecasts, LeCun-normal, 5 × 2×128 members",
                 {**VARIANCE, **FORECAST, **LECUN, "model.ensemble.hidden": [128, 128]}),
    "vfl-epochs": ("Σσ², α on forecasts, LeCun-normal, 100 epochs per fit",
                   {**VARIANCE, **FORECAST, **LECUN, "model.ensemble.epochs": 100}),
    "vf-big-planner": ("Σσ², α on forecasts, 500 candidates × 5 iterations × horizon 20",
                       {**VARIANCE, **FORECAST, **BIG_PLANNER}),
    "vf-wide": ("Σσ², α on forecasts, 5 × 2×128 members",
                {**VARIANCE, **FORECAST, "model.ensemble.hidden": [128, 128]}),
    "reference-model": ("the reference's ensemble and training", REFERENCE_MODEL),
    "reference-like": ("the reference's ensemble, Σσ², α on forecasts, β = 2",
                       {**REFERENCE_MODEL, **VARIANCE, **FORECAST, "mpc.beta": 2.0}),
    # The default preset's 10-seed tables: every strategy, the zero-shot tasks solved after
    # episodes 0, 3, 6 and 9 (each that episode's return); H-UCRL apart, exploring on
    # keep-down as in the paper (a reward-free strategy takes no task).
    "baselines": ("the default preset, every reward-free strategy",
                  {"preset": "default", "zero_shot_every": 3}),
    "beta-half": ("the default preset, β = 0.5", {"preset": "default", "mpc.beta": 0.5}),
    "default-probe": ("the default preset (seeds 10–14, beside beta-half)", {"preset": "default"}),
    "forecast-1": ("the default preset, α fitted on the last episode's forecasts only",
                   {"preset": "default", "forecast_episodes": 1}),
    "baselines-hucrl": ("the default preset, H-UCRL on keep-down",
                        {"preset": "default", "zero_shot_every": 3,
                         "exploration_task": "keep-down"}),
    # The default preset on the exact GP, with examples/configs/pendulum_gp.toml's shorter
    # episodes and smaller planner (an exact GP's variance costs O(N²) per query); run on
    # seeds 10–19, as its hyperparameter policy was tuned on 0–2.
    "gp-default": ("the default preset on the exact GP", {"preset": "default", **GP}),
    "gp-information-gain": ("the default preset on the exact GP, the log information gain "
                            "(the reference's GP experiment explores on Σ log σ²)",
                            {"preset": "default", **GP, "mpc.reward": "information-gain"}),
    "gp-fast": ("the fast preset on the exact GP", {"preset": "fast", **GP}),
    "cartpole-default": ("the default preset on the cart-pole",
                         {"preset": "default", "zero_shot_every": 3}),
}

# The study's cells: each a change of the fast preset, on seeds 10–14.
STUDY = [c for c in CELLS if c not in
         ("default", "baselines", "baselines-hucrl", "forecast-1", "beta-half", "default-probe",
          "gp-default",
          "gp-information-gain",
          "gp-fast", "cartpole-default")]

# Cells on another system or model than the pendulum ensemble.
SYSTEM = {
    "baselines": ("pendulum", "ensemble"),
    "baselines-hucrl": ("pendulum", "ensemble"),
    "gp-default": ("pendulum", "gp"),
    "gp-information-gain": ("pendulum", "gp"),
    "gp-fast": ("pendulum", "gp"),
    "cartpole-default": ("cartpole", "ensemble"),
}


def seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def spec(cell: str, strategies: list[str], seed_list: list[int], episodes: int) -> dict:
    # Every cell is a change of the fast preset (the default until this study).
    settings = {"preset": "fast", "episodes": episodes, "zero_shot_every": 1000}
    settings.update(nested(CELLS[cell][1]))
    return {
        "sweep": {"name": cell},
        "settings": settings,
        "axes": {"env": [SYSTEM.get(cell, ("pendulum", "ensemble"))[0]],
                 "model": [SYSTEM.get(cell, ("pendulum", "ensemble"))[1]], "strategy": strategies,
                 "seeds": seed_list},
    }


def nested(flat: dict) -> dict:
    out: dict = {}
    for path, value in flat.items():
        node = out
        *parents, leaf = path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def run(args: argparse.Namespace) -> None:
    import rfx

    RESULTS.mkdir(parents=True, exist_ok=True)
    for cell in args.cells:
        if cell not in CELLS:
            sys.exit(f"unknown cell {cell!r}: expected one of {', '.join(CELLS)}")
    for cell in args.cells:
        result = rfx.sweep(spec(cell, args.strategies.split(","), seeds(args.seeds),
                                args.episodes),
                           out=SWEEPS / cell, workers=args.workers, cpus_per_run=1)
        shutil.copyfile(result.table, RESULTS / f"{cell}.csv")
        shutil.copyfile(SWEEPS / cell / "sweep.json", RESULTS / f"{cell}.sweep.json")


def rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def number(v: str) -> float | None:
    return float(v) if v not in ("", None) else None


def episodes_to_criterion(episodes: dict[int, dict]) -> int | None:
    """The episodes of data after which one run first meets the criterion (its reference-set
    rows by CSV episode), or None: never, or its task at the end falls short."""
    sigma, error, task, least = CRITERION[episodes[max(episodes)]["env"]]
    final = number(episodes[max(episodes)][task])
    if final is None or final < least:
        return None
    return next((k + 1 for k in sorted(episodes)
                 if float(episodes[k]["max_sigma"]) <= sigma
                 and float(episodes[k]["mean_error"]) <= error), None)


def summary(args: argparse.Namespace) -> None:
    print("| cell | strategy | seeds | max Σσ after episode 1 / 3 / 5 / 10 (median) "
          "| mean error after 10 | the task at the end (swing-up; cart-pole: balance) "
          "| episodes to criterion (per seed) "
          "| reached within 10 | plan s / episode |")
    print("|---|---|---|---|---|---|---|---|---|")
    for cell in CELLS:
        path = RESULTS / f"{cell}.csv"
        if not path.exists():
            continue
        runs: dict[tuple[str, str], dict[int, dict]] = defaultdict(dict)
        for r in rows(path):
            if r["set"] != "reference":
                continue
            runs[(r["strategy"], r["seed"])][int(r["episode"])] = r
        by_strategy: dict[str, list[dict[int, dict]]] = defaultdict(list)
        for (strategy, _), episodes in sorted(runs.items(), key=lambda kv: int(kv[0][1])):
            by_strategy[strategy].append(episodes)
        for strategy, per_seed in by_strategy.items():
            def at(k: int, column: str) -> str:
                v = [number(e[k - 1][column]) for e in per_seed if k - 1 in e]
                v = [x for x in v if x is not None]
                return f"{statistics.median(v):.3g}" if v else "–"

            last = max(max(e) for e in per_seed) + 1
            reached = [episodes_to_criterion(e) for e in per_seed]
            within = sum(1 for h in reached if h is not None and h <= 10)
            task = CRITERION[per_seed[0][max(per_seed[0])]["env"]][2]
            swing = [number(e[max(e)][task]) for e in per_seed]
            swing = [s for s in swing if s is not None]
            plan = [float(e[k]["plan_seconds"]) for e in per_seed for k in e if k > 0]
            swing_text = f"{statistics.median(swing):.0f}" if swing else "–"
            plan_text = f"{statistics.median(plan):.1f}" if plan else "–"
            sigmas = " / ".join(at(k, "max_sigma") for k in (1, 3, 5, min(10, last)))
            hits = ", ".join(str(h) if h else "–" for h in reached)
            print(f"| {cell} | {strategy} | {len(per_seed)} | {sigmas} | "
                  f"{at(min(10, last), 'mean_error')} | {swing_text} | {hits} | "
                  f"{within}/{len(per_seed)} | {plan_text} |")


def front(args: argparse.Namespace) -> None:
    """What each cell reaches after its last episode against its planning seconds per
    episode: the reference set's raw max Σσ_ep and mean true error, median and min–max over
    seeds, with the criterion's lines; the label counts the seeds that met the whole
    criterion (swing-up included) within 10 episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(17, 5), sharex=True)
    # The study's cells (seeds 10–14); the default preset is judged apart, on seeds 0–9.
    cells = [c for c in CELLS if c in STUDY and (RESULTS / f"{c}.csv").exists()]
    censored = 11  # where a run that never met the criterion within 10 episodes is drawn
    for i, cell in enumerate(cells):
        runs: dict[str, dict[int, dict]] = defaultdict(dict)
        for r in rows(RESULTS / f"{cell}.csv"):
            if r["set"] == "reference" and r["strategy"] == "opax":
                runs[r["seed"]][int(r["episode"])] = r
        if not runs:
            continue
        plan, hits = [], []
        sigma = [float(e[max(e)]["max_sigma"]) for e in runs.values()]
        error = [float(e[max(e)]["mean_error"]) for e in runs.values()]
        for e in runs.values():
            plan.extend(float(e[k]["plan_seconds"]) for k in e if k > 0)
            hit = episodes_to_criterion(e)
            hits.append(hit if hit is not None and hit <= 10 else censored)
        reached = sum(h < censored for h in hits)
        x = statistics.median(plan)
        for ax, v in zip(axes, (sigma, error, hits)):
            m = statistics.median(v)
            ax.errorbar([x], [m], yerr=[[m - min(v)], [max(v) - m]], fmt="o", capsize=3)
            ax.annotate(f"{cell} ({reached}/{len(v)})", (x, m), textcoords="offset points",
                        xytext=(6, (i % 3 - 1) * 7), fontsize=7)
    for ax, line, name in zip(axes, (SIGMA, ERROR), ("raw max Σσ_ep", "mean true error")):
        ax.axhline(line, color="grey", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_ylabel(f"{name} after the last episode (median, min–max)")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("planning seconds per exploration episode (one thread, median)")
    axes[0].set_title("uncertainty on the reference set (criterion 0.03)")
    axes[1].set_title("error against the truth there (criterion 0.005)")
    axes[2].set_title("episodes to the whole criterion (11: not within 10)")
    axes[2].set_ylabel("episodes of data (median, min–max over seeds)")
    axes[2].axhline(10.5, color="grey", lw=0.8, ls="--")
    axes[2].set_ylim(0, 12)
    fig.suptitle("Pendulum ensemble, OpAX, 10 episodes, seeds 10–14; "
                 "label: seeds meeting the criterion within 10")
    out = RESULTS / "front.png"
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


def quartiles(v: list[float]) -> str:
    """`median [q1, q3]` over seeds, as the paper reports its 10 seeds."""
    def f(x: float) -> str:
        return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"

    if not v:
        return "–"
    if len(v) == 1:
        return f(v[0])
    q1, q2, q3 = statistics.quantiles(v, n=4, method="inclusive")
    return f"{f(q2)} [{f(q1)}, {f(q3)}]"


def by_run(cells: list[str], set_name: str) -> dict[str, list[dict[int, dict]]]:
    """The cells' rows of one evaluation set: per strategy, one {CSV episode: row} per seed."""
    runs: dict[tuple[str, str], dict[int, dict]] = defaultdict(dict)
    for cell in cells:
        for r in rows(RESULTS / f"{cell}.csv"):
            if r["set"] == set_name:
                runs[(r["strategy"], r["seed"])][int(r["episode"])] = r
    out: dict[str, list[dict[int, dict]]] = defaultdict(list)
    for (strategy, _), episodes in sorted(runs.items(), key=lambda kv: int(kv[0][1])):
        out[strategy].append(episodes)
    return out


def table(args: argparse.Namespace) -> None:
    """Per strategy, median [interquartile range] over seeds after each episode the zero-shot
    tasks were solved: an evaluation set's raw max Σσ_ep and mean true error, and each
    task's return in that episode."""
    per = by_run(args.cells, args.set)
    tasks = [t for t in ("swing-up", "keep-down", "balance")
             if any(t in e[0] for runs in per.values() for e in runs)]
    solved = sorted({k for runs in per.values() for e in runs for k in e
                     if any(number(e[k].get(t, "")) is not None for t in tasks)})
    every = sorted({k for runs in per.values() for e in runs for k in e})
    early = [k for k in every if k < 5 or k in solved]
    for column, title, at in [("max_sigma", f"raw max Σσ_ep, {args.set} set", early),
                              ("mean_error", f"mean true error, {args.set} set", early),
                              *[(t, f"zero-shot {t} return", solved) for t in tasks]]:
        print(f"\n{title}, median [q1, q3] over seeds, after each number of episodes\n")
        print("| strategy | seeds | " + " | ".join(f"{k + 1}" for k in at) + " |")
        print("|---|---|" + "---|" * len(at))
        for strategy, runs in per.items():
            cells = []
            for k in at:
                v = [number(e[k][column]) for e in runs if k in e]
                cells.append(quartiles([x for x in v if x is not None]))
            print(f"| {strategy} | {len(runs)} | " + " | ".join(cells) + " |")
    # A model's σ should fall as data come in; count where it rose instead.
    print(f"\nepisodes after which raw max Σσ_ep on the {args.set} set rose above twice the "
          "previous episode's (from the third on), of all seeds' such episodes\n")
    for strategy, runs in per.items():
        rises = sum(1 for e in runs for k in e if k >= 2 and k - 1 in e
                    and float(e[k]["max_sigma"]) > 2 * float(e[k - 1]["max_sigma"]))
        total = sum(1 for e in runs for k in e if k >= 2 and k - 1 in e)
        print(f"- {strategy}: {rises} of {total}")


def coverage(args: argparse.Namespace) -> None:
    """How often the interval the planner uses (μ ± β α σ_ep, per output) holds the truth on
    each evaluation set from episode `--from` on: per strategy and output, the median over
    seeds of each run's mean coverage over those episodes, its range over seeds, and the same
    for the joint coverage (all outputs at once); beside the level a calibrated Gaussian
    interval of that width has, 2Φ(β) − 1."""
    betas = {json.loads((RESULTS / f"{c}.sweep.json").read_text())["spec"]["settings"]
             .get("mpc", {}).get("beta", 1.0) for c in args.cells}
    if len(betas) != 1:
        sys.exit(f"the cells plan with different β: {sorted(betas)}")
    beta = betas.pop()
    level = math.erf(beta / math.sqrt(2.0))
    print(f"β = {beta}: a calibrated Gaussian interval μ ± β α σ holds {level:.3f}; "
          f"episodes of data ≥ {args.start}\n")
    print("| set | strategy | seeds | per output: median (min–max) over seeds | joint |")
    print("|---|---|---|---|---|")
    for set_name in args.sets.split(","):
        for strategy, runs in by_run(args.cells, set_name).items():
            per_output: list[list[float]] = []
            joint: list[float] = []
            for e in runs:
                late = [e[k] for k in sorted(e) if k + 1 >= args.start]
                dims = [[float(x) for x in r["coverage_per_output"].split(";")] for r in late]
                per_output.append([statistics.fmean(d) for d in zip(*dims)])
                joint.append(statistics.fmean(float(r["coverage"]) for r in late))
            outputs = []
            for j, v in enumerate(zip(*per_output)):
                outputs.append(f"{statistics.median(v):.2f} ({min(v):.2f}–{max(v):.2f})")
            print(f"| {set_name} | {strategy} | {len(runs)} | " + "; ".join(outputs)
                  + f" | {statistics.median(joint):.2f} ({min(joint):.2f}–{max(joint):.2f}) |")


def main() -> None:
    global RESULTS, SWEEPS
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--results", default=RESULTS.name,
                   help="results/NAME and sweeps/NAME: where cells are written and read "
                        "(another name reruns cells beside the committed ones)")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run cells as sweeps")
    r.add_argument("cells", nargs="+")
    r.add_argument("--seeds", default="10-14")
    r.add_argument("--strategies", default="opax")
    r.add_argument("--episodes", type=int, default=10)
    r.add_argument("--workers", type=int, default=2)
    r.set_defaults(go=run)
    s = sub.add_parser("summary", help="print the study's table from results/")
    s.set_defaults(go=summary)
    f = sub.add_parser("front", help="draw results/sample_efficiency/front.png")
    f.set_defaults(go=front)
    t = sub.add_parser("table", help="cells' 10-seed tables, median and quartiles")
    t.add_argument("cells", nargs="+")
    t.add_argument("--set", default="reference", help="the evaluation set (reference, wide)")
    t.set_defaults(go=table)
    c = sub.add_parser("coverage", help="cells' interval coverage, per output")
    c.add_argument("cells", nargs="+")
    c.add_argument("--sets", default="reference,wide")
    c.add_argument("--from", dest="start", type=int, default=3,
                   help="the first episode of data counted (the first is random)")
    c.set_defaults(go=coverage)
    args = p.parse_args()
    RESULTS, SWEEPS = ROOT / "results" / args.results, ROOT / "sweeps" / args.results
    args.go(args)


if __name__ == "__main__":
    main()
