"""Exploration of Gymnasium's MuJoCo systems: each strategy's model on held-out transitions of
a mix of behaviours, on the other strategies' data (cross-evaluation), and its zero-shot
returns on the shipped tasks.

    .venv/bin/python scripts/high_dim.py run Reacher-v5 --strategies opax,random --seeds 0-4 \\
        --episodes 15 [--cell NAME] [--set KEY=VALUE ...]
    .venv/bin/python scripts/high_dim.py table [CELL ...]  # every cell run so far, or these
    .venv/bin/python scripts/high_dim.py diagnose Reacher-v5 --seed 0 [--set ...]  # where each explored
    .venv/bin/python scripts/high_dim.py cost             # seconds per episode, both cores
    .venv/bin/python scripts/high_dim.py ceiling Reacher-v5 --seeds 5-9 --episodes 20  # the best data
    .venv/bin/python scripts/high_dim.py same ceiling_Reacher-v5 Reacher_default  # same runs?

``run`` explores with ``rfx.compare`` (two worker processes, one engine thread each) on the
foreign-system preset with the ``--set`` overrides (dotted keys, TOML values:
``--set mpc.trust_region=3``), and writes ``results/high_dim/<cell>.json``: per run the
per-episode metrics on the default evaluation set (``eval``: held-out transitions of a
separate instance under uniform, bang-bang and random-walk actions, drawn from the run's
seed), the final zero-shot returns, the episode timings, and the cross-evaluation of every
final model on the other strategies' transitions (1000 per run, pooled over seeds). ``table``
prints, per cell and strategy, the medians over seeds (with ``last 5``, the mean error of
the last five episodes, and ``largest jump``, the largest change between two consecutive
episodes among the last ten in any seed). ``ceiling`` asks how far the data alone can
take the model: it refits, with one long fit each, the preset's model on OpAX's and random's
transitions and on as many transitions drawn from the evaluation set's own mix of behaviours
(fresh instances, other seeds: the ideal data for that set), and measures each on the run's
evaluation set. It needs the release build of the module (``maturin develop --release``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "high_dim"


def seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def nested(pairs: list[str]) -> dict:
    config: dict = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        node = config
        *path, leaf = key.split(".")
        for k in path:
            node = node.setdefault(k, {})
        node[leaf] = tomllib.loads(f"v = {value}")["v"]
    return config


def run(args) -> None:
    import rfx

    config = nested(args.set)
    cell = args.cell or f"{args.env}"
    # Read before the run: the tree may change while it runs, the loaded code does not.
    commit = _commit()
    started = time.time()
    comparison = rfx.compare(env=args.env, strategies=args.strategies.split(","),
                             seeds=seeds(args.seeds), processes=args.processes,
                             episodes=args.episodes, config=config or None)
    # One strategy has no other strategies' data to be measured on.
    cross = comparison.cross_evaluation() if len(comparison.by_strategy()) > 1 else None
    runs = []
    for r in comparison.results:
        last = r.episodes[-1]
        runs.append({
            "strategy": r.strategy,
            "seed": r.seed,
            "max_sigma": r.max_sigma("eval").tolist(),
            "mean_error": r.model_error("eval").tolist(),
            "coverage": r.coverage("eval").tolist(),
            "returns": {t: r.returns(t).tolist() for t in r.task_names()},
            "final_returns": dict(last["zero_shot"]),
            "timings": {k: v.tolist() for k, v in r.timings().items()},
            "seconds": r.seconds,
        })
    out = {
        "env": args.env,
        "cell": cell,
        "command": " ".join(["scripts/high_dim.py"] + sys.argv[1:]),
        "overrides": config,
        "commit": commit,
        "episodes": args.episodes,
        "wall_seconds": time.time() - started,
        "threads": os.environ.get("RAYON_NUM_THREADS"),
        "runs": runs,
        "cross": [] if cross is None else cross.to_dict(orient="records"),
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{cell}.json").write_text(json.dumps(out, indent=1))
    table_of(out)


def _commit() -> str:
    import subprocess

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()

    try:
        head = git("rev-parse", "--short", "HEAD")
        # Code that ran but is not the commit's: the record must not claim the commit.
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", "crates", "scripts")
        return head + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def median(values):
    values = [v for v in values if v == v]
    return statistics.median(values) if values else float("nan")


def table_of(out: dict) -> None:
    print(f"## {out['cell']} ({out['env']}, {out['episodes']} episodes, "
          f"overrides {json.dumps(out['overrides'])})")
    strategies = list(dict.fromkeys(r["strategy"] for r in out["runs"]))
    tasks = list(dict.fromkeys(t for r in out["runs"] for t in r["final_returns"]))
    head = ["strategy", "seeds", "eval error", "last 5", "largest jump", "eval max σ",
            "coverage", "cross (pooled)"]
    head += [f"{t}" for t in tasks] + ["s/episode", "last fit s"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for s in strategies:
        rs = [r for r in out["runs"] if r["strategy"] == s]
        cross = [c["mean_error"] for c in out["cross"] if c["strategy"] == s and c["on"] == "pooled"]
        # A model that swings between episodes is judged by its last few, not its last one.
        last = [statistics.fmean(r["mean_error"][-5:]) for r in rs]
        jump = max((abs(a - b) for r in rs
                    for a, b in zip(r["mean_error"][-10:], r["mean_error"][-9:])),
                   default=float("nan"))
        cells = [s, str(len(rs)),
                 f"{median([r['mean_error'][-1] for r in rs]):.3f}",
                 f"{median(last):.3f}", f"{jump:.2f}",
                 f"{median([r['max_sigma'][-1] for r in rs]):.3f}",
                 f"{median([r['coverage'][-1] for r in rs]):.2f}",
                 f"{median(cross):.3f}"]
        cells += [f"{median([r['final_returns'].get(t, float('nan')) for r in rs]):.1f}"
                  for t in tasks]
        per_episode = [x for r in rs for x in r["timings"]["seconds"][1:]]
        cells.append(f"{median(per_episode):.1f}")
        cells.append(f"{median([r['timings']['fit_seconds'][-1] for r in rs]):.1f}")
        print("| " + " | ".join(cells) + " |")
    print()


def diagnose(args) -> None:
    """Per strategy, one run's final per-output held-out error, its model's σ_ep and σ_al on
    its own data, and percentiles of |observation| over the data: where it went."""
    import numpy as np

    import rfx

    np.set_printoptions(precision=3, suppress=True, linewidth=120)
    for strategy in args.strategies.split(","):
        r = rfx.explore(env=args.env, strategy=strategy, seed=args.seed, episodes=args.episodes,
                        progress=False, tasks=[], config=nested(args.set) or None)
        x, y = r.data
        p = r.model.predict(x)
        d = y.shape[1]
        print(f"{args.env} {strategy} seed {args.seed}, {args.episodes} episodes")
        print("  held-out error per output", r.model_error("eval", per_dim=True)[-1])
        print("  own data: σ_ep", p.epistemic_std.mean(0), "σ_al", p.aleatoric_std.mean(0))
        print("  |obs| median", np.median(np.abs(x[:, :d]), axis=0))
        print("  |obs| p95   ", np.percentile(np.abs(x[:, :d]), 95, axis=0))
        if args.env.startswith("Reacher"):
            reacher_limit(r, args.seed)


def reacher_limit(r, seed: int) -> None:
    """Reacher's error near the second joint's limit (|q₂| ≤ 3 rad in its model) and away
    from it, on the run's own evaluation set (rebuilt from its seed), and how much of the
    training data was near it."""
    import gymnasium as gym
    import numpy as np

    from rfx.explore import _episode_steps, _visited_transitions

    env = gym.make("Reacher-v5")
    low, high = (env.action_space.low.astype(float), env.action_space.high.astype(float))
    x, y = _visited_transitions(env, seed, low, high, _episode_steps(env) or 200)
    env.close()
    error = np.abs(r.model.predict(x).mean - y)
    parts, trained = reacher_parts(x), reacher_parts(r.data[0])
    at = parts["stop"]
    qd2 = error[:, 7]
    top = np.sort(qd2)[-len(qd2) // 20:].sum() / qd2.sum()
    print(f"  eval error {error.sum(1).mean():.3f} (the run's: {r.model_error('eval')[-1]:.3f})")
    print(f"  q̇₂ error: percentiles 50/90/99 {np.percentile(qd2, [50, 90, 99]).round(2)}, "
          f"the worst 5 % of points carry {top:.0%} of it")
    print(f"  |q₂| > {LIMIT_BAND} rad: {at.mean():.0%} of the evaluation set, q̇₂ error there "
          f"{qd2[at].mean():.2f}, elsewhere {qd2[~at].mean():.2f}; "
          f"{trained['stop'].mean():.0%} of the training data")
    total, still = error.sum(1), parts["slow"]
    print(f"  both |q̇| < {SLOW} rad/s away from the stop: {still.mean():.0%} of the evaluation "
          f"set, error there {total[still].mean():.3f}, at the stop {total[at].mean():.3f}, "
          f"elsewhere {total[parts['elsewhere']].mean():.3f}; {trained['slow'].mean():.0%} of "
          "the training data")


#: Reacher's second joint stops at ±3 rad; within 0.2 rad of it a step can hit the stop.
LIMIT_BAND = 2.8
#: Joint speeds (rad/s) below which the arm is nearly still, as at the end of a reach.
SLOW = 2.0


def cost(args) -> None:
    """Seconds of each part of an exploration episode (the second one: planned), and of
    solving the shipped tasks, per system, on all the machine's cores: results/high_dim/cost.json."""
    import rfx

    out = {}
    for env in args.envs.split(","):
        started = time.time()
        r = rfx.explore(env=env, strategy="opax", seed=0, episodes=2, progress=False)
        timings = {k: v.tolist() for k, v in r.timings().items()}
        out[env] = {"timings": timings, "wall": time.time() - started,
                    "steps": r.config["steps"], "zero_shot_steps": r.config["zero_shot_steps"],
                    "tasks": r.task_names()}
        print(env, {k: round(v[1], 2) for k, v in timings.items()}, flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "cost.json").write_text(json.dumps(
        {"threads": os.environ.get("RAYON_NUM_THREADS", "all"), "commit": _commit(),
         "runs": out}, indent=1))


#: Seeds of the ideal data's instances: far from any run's seed, so never its evaluation set.
IDEAL_SEEDS = 1_000_000


def ceiling(args) -> None:
    """Per seed, the held-out error of a model refitted from scratch on: OpAX's and random's
    transitions (runs with the preset), and ``n`` and ``2n`` transitions of the evaluation
    mix from other instances (``n``: random's count). The model is the preset's ensemble
    with a long fit (``--epochs``, ``--max-steps``) or a sparse GP (``--model sparse-gp``),
    the same fit for every data set, so only the data differ:
    results/high_dim/ceiling_<env>[_sparse-gp].json."""
    import numpy as np

    import gymnasium as gym
    import rfx
    from rfx.explore import _episode_steps, _visited_transitions
    from rfx.models import Ensemble, SparseGaussianProcess

    commit = _commit()
    chosen = seeds(args.seeds)
    comparison = rfx.compare(env=args.env, strategies=["opax", "random"], seeds=chosen,
                             processes=args.processes, episodes=args.episodes)
    model_settings = rfx.explorer_config(args.env)["model"]
    env = gym.make(args.env)
    low, high = env.action_space.low.astype(float), env.action_space.high.astype(float)
    steps = _episode_steps(env) or 200

    def mix(seed: int, first: int, n: int):
        # Whole evaluation-style sets from instances seeded apart, then a seeded subset of n.
        xs, ys, k = [], [], 0
        while sum(len(x) for x in xs) < n:
            x, y = _visited_transitions(env, IDEAL_SEEDS + 1000 * seed + first + k, low,
                                        high, steps)
            xs.append(x)
            ys.append(y)
            k += 1
        x, y = np.vstack(xs), np.vstack(ys)
        keep = np.random.default_rng([IDEAL_SEEDS, seed, first]).choice(len(x), n, replace=False)
        return x[keep], y[keep]

    rows = []
    for seed in chosen:
        runs = {r.strategy: r for r in comparison.results if r.seed == seed}
        ex, ey = _visited_transitions(env, seed, low, high, steps)
        n = len(runs["random"].data[0])
        sets = {"opax": runs["opax"].data, "random": runs["random"].data,
                "ideal n": mix(seed, 0, n), "ideal 2n": mix(seed, 500, 2 * n)}
        row = {"seed": seed, "n": n,
               "as run": {s: float(r.model_error("eval")[-1]) for s, r in runs.items()}}
        # Where a reach is decided (slow), the impacts (stop), and the rest.
        parts = reacher_parts(ex) if args.env.startswith("Reacher") else None
        for name, (x, y) in sets.items():
            if args.model == "ensemble":
                model = Ensemble(**dict(model_settings["ensemble"], epochs=args.epochs,
                                        max_steps=args.max_steps, seed=seed))
            else:
                model = SparseGaussianProcess(**dict(model_settings["sparse_gp"],
                                                     inducing_points=args.inducing))
            model.fit(x, y)
            error = np.abs(model.predict(ex).mean - ey).sum(1)
            row[name] = float(error.mean())
            if parts is not None:
                row.setdefault("parts", {})[name] = {
                    "error": {k: float(error[m].mean()) for k, m in parts.items()},
                    "data": {k: float(m.mean()) for k, m in reacher_parts(x).items()
                             if k != "elsewhere"},
                }
        rows.append(row)
        print(seed, {k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()},
              flush=True)
    env.close()
    RESULTS.mkdir(parents=True, exist_ok=True)
    suffix = "" if args.model == "ensemble" else f"_{args.model}"
    out = {"env": args.env, "command": " ".join(["scripts/high_dim.py"] + sys.argv[1:]),
           "commit": commit, "episodes": args.episodes, "model": args.model,
           "epochs": args.epochs, "max_steps": args.max_steps, "inducing": args.inducing,
           "rows": rows}
    (RESULTS / f"ceiling_{args.env}{suffix}.json").write_text(json.dumps(out, indent=1))
    ceiling_table(out)


def same(args) -> None:
    """Whether a ceiling record's runs ended where a cell's runs of the same strategies and
    seeds did, bit for bit (their final held-out errors)."""
    ceiling = json.loads((RESULTS / f"{args.ceiling}.json").read_text())
    cell = json.loads((RESULTS / f"{args.cell}.json").read_text())
    final = {(r["strategy"], r["seed"]): r["mean_error"][-1] for r in cell["runs"]}
    pairs = [(final.get((s, r["seed"])), e) for r in ceiling["rows"]
             for s, e in r["as run"].items()]
    equal = sum(a == b for a, b in pairs)
    print(f"{args.ceiling} against {args.cell}: {equal} of {len(pairs)} final errors equal")
    if equal != len(pairs):
        sys.exit(1)


def ceiling_table(out: dict) -> None:
    """The medians over seeds of a ``ceiling`` record, and the ratios of those medians (as
    the goal's table takes them)."""
    names = ["opax", "random", "ideal n", "ideal 2n"]
    rows = out["rows"]
    fit = (f"the ensemble, one long fit ({out['epochs']} epochs, at most {out['max_steps']} "
           "steps)" if out.get("model", "ensemble") == "ensemble"
           else f"a sparse GP, {out['inducing']} inducing points")
    print(f"## ceiling: {out['env']}, {out['episodes']} episodes, seeds "
          f"{','.join(str(r['seed']) for r in rows)}, refitted: {fit}\n")
    ratios = ["ideal n", "ideal 2n", "opax"]
    print("| | " + " | ".join(names) + " | "
          + " | ".join(f"random ÷ {k}" for k in ratios) + " |")
    print("|---" * (len(names) + len(ratios) + 1) + "|")
    med = {k: median([r[k] for r in rows]) for k in names}
    print("| refitted | " + " | ".join(f"{med[k]:.2f}" for k in names) + " | "
          + " | ".join(f"{med['random'] / med[k]:.2f}×" for k in ratios) + " |")
    run = {k: median([r["as run"][k] for r in rows]) for k in ("opax", "random")}
    print(f"| as run | {run['opax']:.2f} | {run['random']:.2f} | | | | | "
          f"{run['random'] / run['opax']:.2f}× |")
    if all("parts" in r for r in rows):
        for part in ("slow", "stop", "elsewhere"):
            cells = [median([r["parts"][k]["error"][part] for r in rows]) for k in names]
            print(f"| error, {part} | " + " | ".join(f"{c:.3f}" for c in cells) + " | | | |")
        for part in ("slow", "stop"):
            cells = [median([r["parts"][k]["data"][part] for r in rows]) for k in names]
            print(f"| data {part} | " + " | ".join(f"{c:.0%}" for c in cells) + " | | | |")
    print()


def reacher_parts(x):
    """Masks of Reacher rows: both joints slow away from the stop, near the second joint's
    stop, and the rest (as ``diagnose`` splits them)."""
    import numpy as np

    # Observation: cos q₁, cos q₂, sin q₁, sin q₂, target, q̇₁, q̇₂, fingertip − target.
    stop = np.abs(np.arctan2(x[:, 3], x[:, 1])) > LIMIT_BAND
    slow = (np.abs(x[:, 6]) < SLOW) & (np.abs(x[:, 7]) < SLOW) & ~stop
    return {"slow": slow, "stop": stop, "elsewhere": ~slow & ~stop}


def table(args) -> None:
    paths = ([RESULTS / f"{c}.json" for c in args.cells] if args.cells
             else sorted(RESULTS.glob("*.json")))
    missing = [p.stem for p in paths if not p.exists()]
    if missing:
        sys.exit(f"no such cell under {RESULTS}: {', '.join(missing)}")
    for path in paths:
        out = json.loads(path.read_text())
        # cost.json holds timings, not a cell of runs.
        if "cell" in out:
            table_of(out)
        elif "rows" in out:
            ceiling_table(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("env")
    r.add_argument("--strategies", default="opax,random")
    r.add_argument("--seeds", default="0-4")
    r.add_argument("--episodes", type=int, default=15)
    r.add_argument("--processes", type=int, default=2)
    r.add_argument("--cell")
    r.add_argument("--set", action="append", default=[])
    t = sub.add_parser("table")
    t.add_argument("cells", nargs="*", help="cells to print (default: all)")
    c = sub.add_parser("cost")
    c.add_argument("--envs", default="Reacher-v5,Swimmer-v5,HalfCheetah-v5")
    g = sub.add_parser("diagnose")
    g.add_argument("env")
    g.add_argument("--strategies", default="opax,random")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--episodes", type=int, default=10)
    g.add_argument("--set", action="append", default=[])
    e = sub.add_parser("ceiling")
    e.add_argument("env")
    e.add_argument("--seeds", default="5-9")
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument("--processes", type=int, default=2)
    e.add_argument("--epochs", type=int, default=2000)
    e.add_argument("--max-steps", type=int, default=100_000)
    e.add_argument("--model", choices=["ensemble", "sparse-gp"], default="ensemble",
                   help="the model refitted (the runs explore with the preset's ensemble)")
    e.add_argument("--inducing", type=int, default=150, help="the sparse GP's, per output")
    m = sub.add_parser("same", help="a ceiling record's runs against a cell's")
    m.add_argument("ceiling")
    m.add_argument("cell")
    args = parser.parse_args()
    if args.command != "cost":
        os.environ.setdefault("RAYON_NUM_THREADS", "1")
    {"run": run, "table": table, "diagnose": diagnose, "cost": cost,
     "ceiling": ceiling, "same": same}[args.command](args)


if __name__ == "__main__":
    main()
