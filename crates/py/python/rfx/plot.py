"""Figures of run logs (matplotlib): uncertainty per episode, zero-shot returns, sigma maps;
and of ``rfx robust`` results: the φ table, parameter sweeps, average against worst case, and
the strategies of ``rfx robust model``.

From the shell, one or several logs (several seeds and strategies are grouped by strategy,
mean and a +/- one standard deviation band over seeds):

    python -m rfx.plot runs/*.mcap --out figures

writes ``uncertainty.png``, ``returns.png``, ``model_error.png`` (the model's mean error
against the true transitions, when the logs measured it) and, per run,
``sigma_map_<run>.png`` (the σ maps, and below them the model's error on the same grid when
the log has it). The JSON
files ``rfx robust ... --out FILE.json`` writes can be given as well (alone or with logs):

    python -m rfx.plot results/robust/*.json --out figures

writes ``phi.png`` (noise), ``sweep.png`` (every sweep file, one line per file and method),
``adversary.png`` and ``model.png``. The CSV of ``examples/rhucrl_pendulum`` gives
``mass_sweep.png``, the pendulum's swing-up return per strategy as its mass is scaled:

    python -m rfx.plot results/rhucrl_pendulum.csv --out figures
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from rfx.logs import Run, load

__all__ = ["uncertainty", "model_error", "returns", "sigma_map", "phi", "sweep", "adversary", "model",
           "mass_sweep", "learning_curves", "attack_table", "rl_summary", "main"]

MASS_SWEEP_HEADER = "seed,strategy,mass,adversary,return"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _runs(runs) -> list[Run]:
    """Logs, paths, or results of ``rfx.explore``/``rfx.compare`` (read from their logs)."""
    if hasattr(runs, "results"):
        runs = runs.results
    if isinstance(runs, (Run, str, Path)) or hasattr(runs, "log"):
        runs = [runs]
    out = []
    for r in runs:
        if isinstance(r, Run):
            out.append(r)
        elif hasattr(r, "log"):
            if r.log is None:
                raise ValueError("a result without a run log: pass log= to rfx.explore")
            out.append(load(r.log))
        else:
            out.append(load(r))
    return out


def _by_strategy(runs: Iterable[Run]) -> dict[str, list[Run]]:
    groups: dict[str, list[Run]] = defaultdict(list)
    for r in runs:
        groups[r.strategy].append(r)
    return dict(groups)


def _finish(fig, out):
    """Saves ``fig`` to ``out`` when given, and returns it."""
    if out is not None:
        fig.savefig(out, dpi=120)
    return fig


def _curves_done(ax, xlabel: str, ylabel: str):
    """Labels a panel of curves against a multiplier and gives it a small legend."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize="small")


def _band(ax, x, values: list[np.ndarray], label: str, log: bool):
    n = min(len(v) for v in values)
    stack = np.stack([v[:n] for v in values])
    mean = stack.mean(axis=0)
    line = ax.plot(x[:n], mean, label=f"{label} ({len(values)} seed{'s' * (len(values) > 1)})")
    if len(values) > 1:
        sd = stack.std(axis=0, ddof=1)
        low = np.maximum(mean - sd, mean * 0.05) if log else mean - sd
        ax.fill_between(x[:n], low, mean + sd, color=line[0].get_color(), alpha=0.2)


def uncertainty(runs, *, evaluation_set: str = "reference", stat: str = "max", out=None):
    """Max (or mean) ``sum_j sigma_ep`` on an evaluation set per episode, one line per
    strategy (mean over seeds with a +/- sd band), log scale."""
    plt = _pyplot()
    runs = _runs(runs)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for strategy, group in _by_strategy(runs).items():
        values = [r.max_sigma(evaluation_set, stat) for r in group]
        _band(ax, group[0].episodes(), values, strategy, log=True)
    ax.set_yscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel(f"{stat} Σσ_ep on the {evaluation_set} set")
    ax.set_title(f"{runs[0].system}: epistemic uncertainty")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return _finish(fig, out)


def model_error(runs, *, evaluation_set: str = "reference", stat: str = "mean", out=None):
    """The model's mean (or max) error ``sum_j |mu_j - ds_j|`` against the true transitions of
    an evaluation set per episode, one line per run (strategy and seed), log scale: the
    truth beside the model's own uncertainty of :func:`uncertainty`. Runs whose log has no
    such measurement (logs written before rfx measured it) are left out."""
    plt = _pyplot()
    runs = _runs(runs)
    drawn = [r for r in runs if evaluation_set in r.error_set_names()]
    if not drawn:
        raise KeyError(f"no run has the model's error on the {evaluation_set} set")
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for r in drawn:
        ax.plot(r.episodes(), r.model_error(evaluation_set, stat), marker=".",
                label=f"{r.strategy} seed {r.seed}")
    ax.set_yscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel(f"{stat} Σ|μ − Δs| on the {evaluation_set} set")
    ax.set_title(f"{drawn[0].system}: model error against the truth")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    return _finish(fig, out)


def returns(runs, *, out=None):
    """Zero-shot return of every task per evaluated episode, one line per strategy."""
    plt = _pyplot()
    runs = _runs(runs)
    tasks = list(runs[0].header.get("tasks", []))
    fig, axes = plt.subplots(1, max(1, len(tasks)), figsize=(5.2 * max(1, len(tasks)), 4.0))
    axes = np.atleast_1d(axes)
    for ax, task in zip(axes, tasks):
        for strategy, group in _by_strategy(runs).items():
            pairs = [r.returns(task) for r in group]
            pairs = [p for p in pairs if len(p[0])]
            if pairs:
                _band(ax, pairs[0][0], [p[1] for p in pairs], strategy, log=False)
        ax.set_xlabel("episode")
        ax.set_ylabel("return")
        ax.set_title(f"zero-shot {task}")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.tight_layout()
    return _finish(fig, out)


def _visited(run: Run, up_to: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The σ map's coordinates of the states visited up to an episode, for the built-in
    systems: (theta, theta_dot) for the pendulum and the cart-pole, (q1, q2) for the arm."""
    layout = {"pendulum": (0, 1, 2), "cartpole": (2, 3, 4), "arm": (0, 1, None)}.get(run.system)
    if layout is None:
        return None
    c, s, w = layout
    obs = np.array([m["observation"] for m in run.messages("/trajectory") if m["episode"] <= up_to])
    if obs.size == 0:
        return None
    angle = np.arctan2(obs[:, s], obs[:, c])
    # The arm's map is over its two joint angles, the second from columns 2 and 3.
    return (angle, obs[:, w]) if w is not None else (angle, np.arctan2(obs[:, 3], obs[:, 2]))


def _log_range(grids: list[np.ndarray]) -> tuple[float, float]:
    """A log colour scale shared by ``grids``: from their smallest positive finite value (at
    least 1e-6) to their largest."""
    values = np.concatenate([g[np.isfinite(g)].ravel() for g in grids])
    positive = values[values > 0]
    low = max(positive.min(), 1e-6) if positive.size else 1e-6
    high = values.max() if values.size else low
    return low, high if high > low else 10 * low


def sigma_map(run, *, episodes: Sequence[int] | None = None, out=None):
    """Heat maps of ``sum_j sigma_ep`` over the logged grid after chosen episodes (default:
    the first, middle and last), with the states visited so far; below them, when the log
    has it (a built-in system's grid, with its true transitions), the model's error
    ``sum_j |mu_j - ds_j|`` on the same grid after the same episodes: where the model is
    wrong beside where it believes it is uncertain. One log colour scale per row."""
    from matplotlib.colors import LogNorm

    plt = _pyplot()
    run = _runs(run)[0]
    available = [m["episode"] for m in run.messages("/sigma_map")]
    if not available:
        raise KeyError(f"{run.path} has no /sigma_map channel")
    if episodes is None:
        episodes = sorted({available[0], available[len(available) // 2], available[-1]})
    maps = [run.sigma_map(e) for e in episodes]
    rows = [("Σσ_ep", f"{run.strategy} seed {run.seed}: σ after episode {{}}", maps)]
    # Logs written before the error grid, and grids without their truth, have σ alone.
    if all(m[3].get("error") is not None for m in maps):
        rows.append(("Σ|μ − Δs|", "error against the truth after episode {}",
                     [run.error_map(e) for e in episodes]))
    fig, axes = plt.subplots(len(rows), len(maps), figsize=(4.6 * len(maps), 4.0 * len(rows)),
                             squeeze=False, constrained_layout=True)
    for row, (label, title, grids) in zip(axes, rows):
        low, high = _log_range([g[2] for g in grids])
        for ax, e, (x, y, values, msg) in zip(row, episodes, grids):
            image = ax.pcolormesh(x, y, np.maximum(values, low), norm=LogNorm(low, high),
                                  shading="auto")
            visited = _visited(run, e)
            if visited is not None:
                ax.plot(visited[0], visited[1], ".", color="white", markersize=1, alpha=0.5)
            ax.set_xlabel(msg["x_name"])
            ax.set_ylabel(msg["y_name"])
            ax.set_title(title.format(e), fontsize="medium")
        fig.colorbar(image, ax=row.tolist(), label=label)
    return _finish(fig, out)


def _robust(path) -> tuple[str, list]:
    """Reads an ``rfx robust --out`` JSON file (or takes an ``rfx.robust`` report): its
    experiment and its records."""
    import json

    records = getattr(path, "results", None)
    if records is None:
        records = json.loads(Path(path).read_text())
    if not isinstance(records, list) or not records:
        raise ValueError(f"{path}: not an rfx robust result (expected a non-empty list)")
    first = records[0]
    for key, kind in (("phi", "noise"), ("points", "sweep"), ("strategy", "model"),
                      ("worst_case", "adversary")):
        if key in first:
            return kind, records
    raise ValueError(
        f"{path}: not an rfx robust result (no phi, points, strategy or worst_case)")


def _name(path) -> str:
    """A result's label: the file's stem, or a report's experiment."""
    experiment = getattr(path, "experiment", None)
    return experiment if experiment is not None else Path(path).stem


def phi(path, *, out=None):
    """Heat map of the robustness ratios φ (rows: test noise, columns: training noise),
    averaged over the methods and seeds of one ``rfx robust noise`` result."""
    kind, tables = _robust(path)
    if kind != "noise":
        raise ValueError(f"{path}: a {kind} result, not a noise table")
    levels = tables[0]["levels"]
    mean = np.mean([np.array(t["phi"]) for t in tables], axis=0)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(4.8, 4.0), constrained_layout=True)
    image = ax.imshow(mean, cmap="viridis")
    for i in range(len(levels)):
        for j in range(len(levels)):
            ax.text(j, i, f"{mean[i, j]:.2f}", ha="center", va="center", color="w")
    ax.set_xticks(range(len(levels)), [str(b) for b in levels])
    ax.set_yticks(range(len(levels)), [str(b) for b in levels])
    ax.set_xlabel("training noise β")
    ax.set_ylabel("test noise β")
    ax.set_title(f"φ, mean over {len(tables)} method × seed tables")
    fig.colorbar(image, ax=ax)
    return _finish(fig, out)


def sweep(paths, *, out=None):
    """Mean return against the parameter's multiplier, one line per file and method (mean and
    a +/- one standard deviation band over seeds)."""
    if not isinstance(paths, (list, tuple)):
        paths = [paths]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    for path in paths:
        kind, runs = _robust(path)
        if kind != "sweep":
            raise ValueError(f"{path}: a {kind} result, not a sweep")
        groups: dict[str, list[np.ndarray]] = defaultdict(list)
        for r in runs:
            groups[r["trained"]["method"]].append(np.array([p["mean"] for p in r["points"]]))
        scales = np.array([p["scale"] for p in runs[0]["points"]])
        for method, values in groups.items():
            _band(ax, scales, values, f"{_name(path)} {method}", log=False)
    _curves_done(ax, "parameter multiplier", "mean return")
    return _finish(fig, out)


def adversary(paths, *, out=None):
    """Average and worst-case return per file and method, mean over seeds."""
    if not isinstance(paths, (list, tuple)):
        paths = [paths]
    labels, average, worst = [], [], []
    for path in paths:
        kind, runs = _robust(path)
        if kind != "adversary":
            raise ValueError(f"{path}: a {kind} result, not an adversary one")
        groups: dict[str, list[tuple[float, float]]] = defaultdict(list)
        for r in runs:
            wc = r["worst_case"]
            groups[r["trained"]["method"]].append((wc["average"], wc["worst"]))
        for method, pairs in groups.items():
            labels.append(f"{_name(path)}\n{method}")
            average.append(np.mean([p[0] for p in pairs]))
            worst.append(np.mean([p[1] for p in pairs]))
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(4.0, 0.8 * len(labels)), 4.0), constrained_layout=True)
    x = np.arange(len(labels))
    ax.bar(x - 0.2, average, 0.4, label="average")
    ax.bar(x + 0.2, worst, 0.4, label="worst case")
    ax.set_xticks(x, labels, fontsize="small")
    ax.set_ylabel("mean return")
    ax.legend()
    return _finish(fig, out)


def model(path, *, out=None):
    """``rfx robust model``: average and worst-case return per strategy on the true system
    (left) and the return as the parameter is scaled (right), means over methods and seeds."""
    kind, runs = _robust(path)
    if kind != "model":
        raise ValueError(f"{path}: a {kind} result, not a model one")
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in runs:
        groups[r["strategy"]].append(r)
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11.0, 4.0), constrained_layout=True)
    names = list(groups)
    x = np.arange(len(names))
    for offset, key, label in ((-0.2, "average", "average"), (0.2, "worst", "worst case")):
        left.bar(x + offset, [np.mean([r["worst_case"][key] for r in groups[n]]) for n in names],
                 0.4, label=label)
    left.set_xticks(x, names, fontsize="small", rotation=20)
    left.set_ylabel("mean return on the true system")
    left.legend()
    for name, rs in groups.items():
        scales = np.array([p["scale"] for p in rs[0]["sweep"]])
        _band(right, scales, [np.array([p["mean"] for p in r["sweep"]]) for r in rs], name,
              log=False)
    _curves_done(right, "parameter multiplier", "mean return, no disturbance")
    return _finish(fig, out)


def mass_sweep(path, *, out=None):
    """The CSV of ``examples/rhucrl_pendulum``: swing-up return against the mass multiplier,
    without a disturbance, one line per strategy (mean and a +/- one standard deviation band
    over seeds)."""
    lines = Path(path).read_text().splitlines()
    if not lines or lines[0] != MASS_SWEEP_HEADER:
        raise ValueError(f"{path}: not an rhucrl_pendulum result (expected the header "
                         f"{MASS_SWEEP_HEADER!r})")
    returns: dict[str, dict[int, dict[float, float]]] = defaultdict(lambda: defaultdict(dict))
    for line in lines[1:]:
        seed, strategy, mass, adversary, value = line.split(",")
        if adversary == "none":
            returns[strategy][int(seed)][float(mass)] = float(value)
    if not returns:
        raise ValueError(f"{path}: no rows without an adversary")
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    for strategy, seeds in returns.items():
        masses = sorted(next(iter(seeds.values())))
        values = [np.array([per_seed[m] for m in masses]) for per_seed in seeds.values()]
        _band(ax, np.array(masses), values, strategy, log=False)
    _curves_done(ax, "mass multiplier", "swing-up return, no disturbance")
    return _finish(fig, out)


def learning_curves(agents, *, out=None):
    """Mean training return against environment steps, one line per agent (``rfx.rl.train``
    results; the adversary's iterations of black-box A-PPO are left out)."""
    if not isinstance(agents, (list, tuple)):
        agents = [agents]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0), constrained_layout=True)
    for agent in agents:
        steps, ret = agent.learning_curve()
        c = agent.config
        ax.plot(steps, ret, label=f"{c['algorithm']} seed {c['seed']}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("mean training return")
    ax.legend(fontsize="small")
    return _finish(fig, out)


def attack_table(rows, *, out=None):
    """Mean return under each attack against ε (rows of ``Agent.attack``; the unattacked
    return is the dashed line)."""
    if hasattr(rows, "rows"):
        rows = rows.rows
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0), constrained_layout=True)
    nominal = [r["mean"] for r in rows if r["attack"] == "none"]
    by_attack: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for r in rows:
        if r["attack"] != "none":
            by_attack[r["attack"]].append((r["epsilon"], r["mean"]))
    for attack, points in by_attack.items():
        points.sort()
        ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", label=attack)
    if nominal:
        ax.axhline(nominal[0], linestyle="--", color="black", label="unattacked")
    ax.set_xlabel("ε (× each observation's std under a random policy)")
    ax.set_ylabel("mean return")
    ax.legend(fontsize="small")
    return _finish(fig, out)


def rl_summary(summaries, *, out=None):
    """``rfx rl compare``: median nominal and strongest-attack return per algorithm (and
    training setting), one panel per ε."""
    if hasattr(summaries, "summaries"):
        summaries = summaries.summaries
    epsilons = sorted({s["epsilon"] for s in summaries})
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(epsilons), figsize=(4.0 * len(epsilons), 4.0),
                             constrained_layout=True, squeeze=False)
    for ax, eps in zip(axes[0], epsilons):
        at = [s for s in summaries if s["epsilon"] == eps]
        algorithms = [s["algorithm"] for s in at]
        labels = []
        for s in at:
            label = s["algorithm"]
            # The variant tells apart an algorithm's settings only where it has several.
            if algorithms.count(s["algorithm"]) > 1 and s.get("variant"):
                label += f"\n{s['variant']}"
            if s["train_epsilon"] > 0:
                label += f"\nε {s['train_epsilon']}"
            if s["train_p_attack"] != 1.0:
                label += f" p {s['train_p_attack']}"
            labels.append(label)
        x = np.arange(len(at))
        ax.bar(x - 0.2, [s["nominal"] for s in at], 0.4, label="nominal")
        ax.bar(x + 0.2, [s["strongest"] for s in at], 0.4, label="strongest attack")
        ax.set_xticks(x, labels, fontsize="small")
        ax.set_title(f"ε = {eps}")
        ax.set_ylabel("median return")
    axes[0][0].legend(fontsize="small")
    return _finish(fig, out)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m rfx.plot", description=__doc__.splitlines()[0])
    p.add_argument("logs", nargs="+", type=Path,
                   help="run logs (.mcap), rfx robust results (.json) and/or the CSV of "
                        "examples/rhucrl_pendulum")
    p.add_argument("--out", type=Path, default=Path("figures"), help="output directory")
    p.add_argument("--set", default="reference", help="evaluation set for the uncertainty plot")
    p.add_argument("--episodes", default=None, help="episodes of the sigma maps, e.g. 0,5,24")
    p.add_argument("--recover", action="store_true", help="also read unfinished logs")
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    results = [path for path in a.logs if path.suffix == ".json"]
    tables = [path for path in a.logs if path.suffix == ".csv"]
    logs = [path for path in a.logs if path.suffix not in (".json", ".csv")]
    written = []
    for path in tables:
        name = "mass_sweep.png" if len(tables) == 1 else f"mass_sweep_{path.stem}.png"
        mass_sweep(path, out=a.out / name)
        written.append(a.out / name)
    by_kind: dict[str, list[Path]] = defaultdict(list)
    for path in results:
        by_kind[_robust(path)[0]].append(path)
    for path in by_kind["noise"]:
        name = "phi.png" if len(by_kind["noise"]) == 1 else f"phi_{path.stem}.png"
        phi(path, out=a.out / name)
        written.append(a.out / name)
    if by_kind["sweep"]:
        sweep(by_kind["sweep"], out=a.out / "sweep.png")
        written.append(a.out / "sweep.png")
    for path in by_kind["model"]:
        name = "model.png" if len(by_kind["model"]) == 1 else f"model_{path.stem}.png"
        model(path, out=a.out / name)
        written.append(a.out / name)
    if by_kind["adversary"]:
        adversary(by_kind["adversary"], out=a.out / "adversary.png")
        written.append(a.out / "adversary.png")
    runs = [load(path, recover=a.recover) for path in logs]
    if runs:
        written += [a.out / "uncertainty.png", a.out / "returns.png"]
        uncertainty(runs, evaluation_set=a.set, out=a.out / "uncertainty.png")
        # Beside σ, the truth: only logs that measured it (older logs have no model_error).
        if any(a.set in r.error_set_names() for r in runs):
            model_error(runs, evaluation_set=a.set, out=a.out / "model_error.png")
            written.append(a.out / "model_error.png")
        returns(runs, out=a.out / "returns.png")
    episodes = [int(e) for e in a.episodes.split(",")] if a.episodes else None
    for r in runs:
        if r.messages("/sigma_map"):
            path = a.out / f"sigma_map_{r.path.name.split('.')[0]}.png"
            sigma_map(r, episodes=episodes, out=path)
            written.append(path)
    for w in written:
        print(w)
    # The figures are files now: free them (main may run many times in one process).
    _pyplot().close("all")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
