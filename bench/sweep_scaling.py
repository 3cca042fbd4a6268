"""A sweep's speed-up from 1 to 2 workers, and what scheduling costs per run, on both backends.

    .venv/bin/maturin develop --release -m crates/py/Cargo.toml
    .venv/bin/python bench/sweep_scaling.py --runs 8 --episodes 2

Runs the same sweep of ``--runs`` points (the pendulum's preset, OpAX on the ensemble, seeds
0…runs−1, ``--episodes`` episodes each, one engine thread per run) on each backend with 1
and with 2 workers, each into a fresh output directory. Reported per configuration: the
sweep's wall time (a Ray instance is started before the clock and reported apart), the sum
and mean of the runs' own seconds (`metrics.json`'s ``seconds``), and the scheduling overhead
per run: the driver's seconds from dispatching a run to holding its record, minus the run's
own seconds (process start, imports, reading the sweep, writing metrics and the table, and
on Ray the task's round trip). The metrics of every configuration are checked equal, bit for
bit, but for the wall-clock fields.
"""

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import rfx


def without_seconds(value):
    if isinstance(value, dict):
        return {k: without_seconds(v) for k, v in value.items() if not k.endswith("seconds")}
    if isinstance(value, list):
        return [without_seconds(v) for v in value]
    return value


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--backends", default="local,ray")
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--json", help="write the measurements here too")
    parser.add_argument("--table", type=int, help="time the table rewrite at this many runs")
    args = parser.parse_args()
    if args.table:
        return table_cost(args.table)
    grid = {"sweep": {"name": "scaling"}, "settings": {"episodes": args.episodes},
            "axes": {"seeds": args.runs}}
    rows, reference = [], None
    root = Path(tempfile.mkdtemp(prefix="rfx-sweep-bench-"))
    try:
        for backend in args.backends.split(","):
            for workers in [int(w) for w in args.workers.split(",")]:
                ray_start = None
                if backend == "ray":
                    import ray

                    t = time.perf_counter()
                    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
                    ray_start = time.perf_counter() - t
                out = root / f"{backend}-{workers}"
                t = time.perf_counter()
                result = rfx.sweep(grid, out=out, backend=backend, workers=workers,
                                   progress=False)
                wall = time.perf_counter() - t
                if backend == "ray":
                    ray.shutdown()
                assert not result.failed and len(result.finished) == args.runs, result.failed
                metrics = {n: without_seconds(r) for n, r in result.records.items()}
                if reference is None:
                    reference = metrics
                assert metrics == reference, f"{backend} × {workers}: other metrics"
                seconds = [result.records[n]["seconds"] for n in result.finished]
                overhead = [result.placement[n]["wall"] - result.records[n]["seconds"]
                            for n in result.finished]
                rows.append({
                    "backend": backend, "workers": workers, "runs": args.runs,
                    "wall_s": wall, "ray_start_s": ray_start,
                    "run_s_sum": sum(seconds), "run_s_mean": statistics.mean(seconds),
                    "overhead_s_mean": statistics.mean(overhead),
                    "overhead_s_max": max(overhead),
                })
                r = rows[-1]
                print(f"{backend:5} × {workers}: wall {wall:7.1f} s"
                      + (f" (+ Ray start {ray_start:.1f} s)" if ray_start else "")
                      + f", runs {r['run_s_mean']:.2f} s each (Σ {r['run_s_sum']:.1f} s), "
                      f"overhead {r['overhead_s_mean']:.3f} s/run "
                      f"({100 * r['overhead_s_mean'] / r['run_s_mean']:.2f} %, "
                      f"max {r['overhead_s_max']:.3f} s)", flush=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print()
    for backend in args.backends.split(","):
        by = {r["workers"]: r for r in rows if r["backend"] == backend}
        if 1 in by and 2 in by:
            print(f"{backend}: speed-up 1 → 2 workers {by[1]['wall_s'] / by[2]['wall_s']:.2f}×; "
                  f"a run alone {by[1]['run_s_mean']:.2f} s, beside another "
                  f"{by[2]['run_s_mean']:.2f} s")
    print("metrics identical across backends and worker counts: ok")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


def table_cost(runs: int) -> None:
    import copy

    from rfx import _rfx

    root = Path(tempfile.mkdtemp(prefix="rfx-sweep-table-"))
    try:
        one = rfx.sweep({"sweep": {"name": "one"}, "axes": {"seeds": [0]},
                         "settings": {"episodes": 1, "steps": 20, "zero_shot_every": 0}},
                        out=root / "one", progress=False)
        real = one.records[one.finished[0]]
        spec = {"sweep": {"name": "big"}, "settings": {"episodes": 25},
                "axes": {"seeds": runs}}
        plan = _rfx.Sweep("big", json.dumps(spec))
        table = plan.table(root / "big")
        marks = {min(100, runs), runs // 2, runs}
        for p in json.loads(plan.points_json()):
            record = dict(real, sweep="big", point=p["name"], index=p["index"],
                          config=p["config"], values=[])
            record["episodes"] = [dict(copy.deepcopy(real["episodes"][0]), episode=i)
                                  for i in range(25)]
            table.add(p["index"], json.dumps(record))
            if p["index"] + 1 in marks:
                t = time.perf_counter()
                path = table.write()
                took = time.perf_counter() - t
                print(f"table of {p['index'] + 1} runs × 25 episodes: rewritten in "
                      f"{1000 * took:.1f} ms ({Path(path).stat().st_size / 1e6:.1f} MB)")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
