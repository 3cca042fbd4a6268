"""Sweeps: a grid of exploration runs, one process per run, resumable.

    result = rfx.sweep("study.toml", out="sweeps/study", workers=2)
    result.to_pandas()

A sweep file (or the same as a dict) names the axes over the settings of one run::

    [sweep]
    name = "study"
    [settings]                 # every run's settings
    episodes = 5
    [axes]                     # one run per combination
    env = ["pendulum", "cartpole"]
    strategy = ["opax", "random"]
    seeds = 3
    "mpc.icem.horizon" = [10, 15]

Every point is checked before anything runs. Each run writes ``runs/<point>/run.mcap`` and,
once finished, ``runs/<point>/metrics.json`` under ``out``; ``results.csv`` is rewritten after
every finished run. Started again, a sweep runs only the points without metrics. A worker that
dies is retried up to ``retries`` times; a run that fails on its own (a bad model fit, say) is
reported, not retried, and the rest of the sweep completes. Ctrl-C stops the sweep and keeps
every finished run.

From a shell: ``python -m rfx.sweep study.toml --out sweeps/study --workers 2``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
import tomllib
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from rfx import _rfx
from rfx.errors import ConfigError

#: The worker's exit status when the run failed on its own: reported, not retried.
RUN_FAILED = 3

BACKENDS = ("local",)


@dataclass
class SweepResult:
    """What a sweep left under ``out``: every point, the finished ones' records, the failed
    ones' reasons, and the merged table."""

    name: str
    out: Path
    points: list[dict] = field(repr=False)
    records: dict[str, dict] = field(repr=False)
    failed: dict[str, str]
    table: Path
    ran: list[str] = field(repr=False, default_factory=list)

    @property
    def finished(self) -> list[str]:
        """The finished points' names, in grid order."""
        return [p["name"] for p in self.points if p["name"] in self.records]

    def to_pandas(self):
        """The merged table (one row per point, episode and evaluation set); needs pandas."""
        import pandas as pd

        return pd.read_csv(self.table)

    @property
    def logs(self) -> list[Path]:
        """The finished points' run logs, in grid order."""
        return [self.out / "runs" / name / "run.mcap" for name in self.finished]

    def plot(self, out: str | os.PathLike | None = None, *, evaluation_set: str = "reference",
             stat: str = "max"):
        """σ per episode of the finished runs, per strategy with a band over the rest (the
        figure of :func:`rfx.plot.uncertainty`; needs matplotlib)."""
        import rfx.plot

        return rfx.plot.uncertainty([str(p) for p in self.logs], evaluation_set=evaluation_set,
                                    stat=stat, out=out)


def _spec(spec: Any) -> tuple[str, dict]:
    """``spec`` (a TOML file or a dict) as its source name and tables."""
    if isinstance(spec, dict):
        return "sweep", spec
    if isinstance(spec, (str, os.PathLike)):
        path = Path(spec)
        try:
            text = path.read_text()
        except OSError as e:
            raise ConfigError(f"sweep file {path}: {e}") from None
        try:
            return str(path), tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{path}: {e}") from None
    raise TypeError(f"sweep: expected a TOML file path or a dict, got {type(spec).__name__}")


def _check_count(name: str, value: Any, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"sweep: {name} = {value!r}: expected an integer ≥ {least}")
    if value < least:
        raise ConfigError(f"sweep: {name} = {value}: expected an integer ≥ {least}")
    return value


def sweep(spec: Any, *, out: str | os.PathLike | None = None, backend: str = "local",
          workers: int | None = None, cpus_per_run: int = 1, retries: int = 2,
          progress: bool = True) -> SweepResult:
    """Runs every point of ``spec`` (a TOML file or a dict) not yet finished under ``out``
    (default ``sweeps/<name>``), ``workers`` at a time (default: CPUs / ``cpus_per_run``),
    each with ``cpus_per_run`` engine threads. See the module documentation."""
    if backend not in BACKENDS:
        raise ConfigError(f"sweep: backend = {backend!r}: expected one of {', '.join(BACKENDS)}")
    cpus_per_run = _check_count("cpus_per_run", cpus_per_run, 1)
    retries = _check_count("retries", retries, 0)
    if workers is None:
        workers = max(1, (os.cpu_count() or 1) // cpus_per_run)
    workers = _check_count("workers", workers, 1)
    source, tables = _spec(spec)
    spec_json = json.dumps(tables)
    name, points_json = _rfx.sweep_points(source, spec_json)
    points = json.loads(points_json)
    out = Path(out) if out is not None else Path("sweeps") / name
    # The output is checked (and the table written) before the first run.
    _rfx.sweep_table(source, spec_json, out)
    (out / "sweep.json").write_text(json.dumps({"source": source, "spec": tables}, indent=1))

    records: dict[str, dict] = {}
    todo = []
    on_disk = json.loads(_rfx.sweep_records(source, spec_json, out))
    for p, done in zip(points, on_disk):
        if done is not None:
            records[p["name"]] = done
        else:
            todo.append(p)
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if progress else (lambda _: None)
    say(f"sweep {name}: {len(points)} runs, {len(records)} finished, {len(todo)} to run "
        f"on {min(workers, max(1, len(todo)))} worker(s) → {out}")
    failed: dict[str, str] = {}
    ran: list[str] = []
    lock = threading.Lock()
    stopping = threading.Event()
    running: dict[str, subprocess.Popen] = {}
    start = time.monotonic()

    def one(point: dict) -> None:
        attempts = 0
        while not stopping.is_set():
            attempts += 1
            code, err = _run_worker(out, point, cpus_per_run, running, lock, stopping)
            if code == 0:
                metrics = out / "runs" / point["name"] / "metrics.json"
                record = json.loads(metrics.read_text())
                with lock:
                    records[point["name"]] = record
                    ran.append(point["name"])
                    _rfx.sweep_table(source, spec_json, out)
                    say(f"[{len(records)}/{len(points)}] {point['name']}: "
                        f"{record['seconds']:.1f} s ({time.monotonic() - start:.0f} s in)")
                return
            if stopping.is_set():
                return
            if code == RUN_FAILED or attempts > retries:
                reason = err.strip().splitlines()[-1] if err.strip() else f"exit status {code}"
                if code != RUN_FAILED:
                    reason = f"worker died {attempts} times (last: {_status(code)}); {reason}"
                with lock:
                    failed[point["name"]] = reason
                say(f"failed {point['name']}: {reason}")
                return
            say(f"retrying {point['name']}: its worker died ({_status(code)}), "
                f"attempt {attempts + 1} of {retries + 1}")

    pool = ThreadPoolExecutor(max(1, min(workers, len(todo))))
    try:
        futures = [pool.submit(one, p) for p in todo]
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
        for f in futures:
            f.result()
    except KeyboardInterrupt:
        stopping.set()

        def forward():
            with lock:
                for proc in running.values():
                    proc.send_signal(signal.SIGINT)

        forward()
        # The running workers finish their logs as interrupted; a second Ctrl-C meanwhile
        # is forwarded too rather than leaving them behind.
        while True:
            try:
                pool.shutdown(wait=True, cancel_futures=True)
                break
            except KeyboardInterrupt:
                forward()
        _rfx.sweep_table(source, spec_json, out)
        say(f"sweep {name} interrupted: {len(records)} of {len(points)} runs finished, kept "
            f"in {out}; run it again to finish the rest")
        raise
    pool.shutdown(wait=True)
    table, _ = _rfx.sweep_table(source, spec_json, out)
    say(f"sweep {name}: {len(records)} of {len(points)} finished"
        + (f", {len(failed)} failed" if failed else "") + f"; table {table}")
    return SweepResult(name=name, out=out, points=points, records=records, failed=failed,
                       table=Path(table), ran=ran)


def _status(code: int) -> str:
    if code < 0:
        try:
            return f"signal {signal.Signals(-code).name}"
        except ValueError:
            return f"signal {-code}"
    return f"exit status {code}"


def _run_worker(out: Path, point: dict, threads: int, running: dict, lock, stopping):
    """One attempt at ``point`` in its own process: its exit status and standard error."""
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    with lock:
        if stopping.is_set():
            return 1, ""
        proc = subprocess.Popen(
            [sys.executable, "-m", "rfx.sweep", "--worker", str(out), str(point["index"])],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            # The driver forwards Ctrl-C itself, once.
            start_new_session=True,
        )
        running[point["name"]] = proc
    try:
        _, err = proc.communicate()
    finally:
        with lock:
            running.pop(point["name"], None)
    return proc.returncode, err


def _worker(out: str, index: int) -> int:
    """Runs point ``index`` of the sweep recorded in ``out/sweep.json``."""
    root = Path(out)
    saved = json.loads((root / "sweep.json").read_text())
    (root / "runs").mkdir(parents=True, exist_ok=True)
    from rfx.errors import RfxError

    points = json.loads(_rfx.sweep_points(saved["source"], json.dumps(saved["spec"]))[1])
    point_dir = root / "runs" / points[index]["name"]
    point_dir.mkdir(parents=True, exist_ok=True)
    # Who runs the point, for whoever must stop it (a test kills it mid-run).
    (point_dir / "worker.pid").write_text(str(os.getpid()))
    try:
        _rfx.sweep_run(saved["source"], json.dumps(saved["spec"]), index, root)
    except KeyboardInterrupt:
        return 130
    except RfxError as e:
        print(f"{type(e).__name__}: {e}", file=sys.stderr)
        return RUN_FAILED
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rfx.sweep",
        description="Run every point of a sweep file not yet finished under --out.")
    parser.add_argument("file", help="the sweep (TOML)")
    parser.add_argument("index", nargs="?", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--out", help="the output directory (default sweeps/<name>)")
    parser.add_argument("--backend", default="local", choices=BACKENDS)
    parser.add_argument("--workers", type=int, help="runs at a time (default: CPUs / cpus)")
    parser.add_argument("--cpus-per-run", type=int, default=1)
    parser.add_argument("--retries", type=int, default=2)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return _worker(args.file, args.index)
    try:
        result = sweep(args.file, out=args.out, backend=args.backend, workers=args.workers,
                       cpus_per_run=args.cpus_per_run, retries=args.retries)
    except KeyboardInterrupt:
        return 130
    except (ConfigError, TypeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 1 if result.failed else 0
