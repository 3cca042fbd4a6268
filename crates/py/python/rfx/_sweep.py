"""Sweeps: a grid of exploration runs on a process pool or a Ray cluster, resumable.

    result = rfx.sweep("study.toml", out="sweeps/study", workers=2)
    result = rfx.sweep("study.toml", out="/shared/study", backend="ray", address="auto")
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
every finished run (and ``results.parquet`` at the end, when pyarrow is installed). Started
again, a sweep runs only the points without metrics. A worker that dies is retried up to
``retries`` times; a run that fails on its own (a bad model fit, say) is reported, not
retried, and the rest of the sweep completes. Ctrl-C stops the sweep and keeps every finished
run.

Backends: ``local`` runs each point in its own process on this machine, ``workers`` at a time;
``ray`` runs each point as a Ray task of ``cpus_per_run`` CPUs on the cluster at ``address``
(``None``: Ray's own lookup, starting a local instance when it finds no cluster; ``"auto"``: an
existing cluster only; ``"local"``: a new local instance of ``workers × cpus_per_run`` CPUs).
Either way a run has ``cpus_per_run`` engine threads, and its results do not depend on the
backend, the thread count or the node it ran on.

From a shell: ``python -m rfx.sweep study.toml --out sweeps/study --backend ray``.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import tomllib
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from rfx import _rfx
from rfx.errors import ConfigError

#: The worker's exit status when the run failed on its own: reported, not retried.
RUN_FAILED = 3

BACKENDS = ("local", "ray")


@dataclass
class SweepResult:
    """What a sweep left under ``out``: every point, the finished ones' records, the failed
    ones' reasons, where each run of this call ran, and the merged table."""

    name: str
    out: Path
    points: list[dict] = field(repr=False)
    records: dict[str, dict] = field(repr=False)
    failed: dict[str, str]
    table: Path
    ran: list[str] = field(repr=False, default_factory=list)
    #: For each point run by this call: the host, process and (on Ray) node that ran it, and
    #: ``wall``, the driver's seconds from dispatching it to holding its record (on the
    #: local backend, of the last attempt; on Ray, of every attempt and any time queued),
    #: against the record's own ``seconds``: the difference is the scheduling's cost.
    placement: dict[str, dict] = field(repr=False, default_factory=dict)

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


class _Progress:
    """A bar over runs on a terminal, one line per event elsewhere (a log file, CI)."""

    def __init__(self, name: str, total: int, done: int, enabled: bool):
        self.name, self.total, self.done, self.failed = name, total, done, 0
        self.enabled = enabled
        self.bar = enabled and sys.stderr.isatty()
        self.start = time.monotonic()
        self.ran = 0

    def say(self, line: str) -> None:
        if self.enabled:
            print(("\r\x1b[2K" if self.bar else "") + line, file=sys.stderr, flush=True)
            self.draw()

    def finished(self, point: str, seconds: float, where: str) -> None:
        self.done += 1
        self.ran += 1
        if not self.bar:
            self.say(f"[{self.done}/{self.total}] {point}: {seconds:.1f} s{where} "
                     f"({time.monotonic() - self.start:.0f} s in)")
        self.draw()

    def draw(self) -> None:
        if not self.bar:
            return
        width = 30
        filled = width * (self.done + self.failed) // max(1, self.total)
        elapsed = time.monotonic() - self.start
        left = self.total - self.done - self.failed
        eta = f", ~{elapsed / self.ran * left:.0f} s left" if self.ran and left else ""
        failed = f", {self.failed} failed" if self.failed else ""
        print(f"\r\x1b[2K{self.name} [{'#' * filled}{'.' * (width - filled)}] "
              f"{self.done}/{self.total}{failed} · {elapsed:.0f} s{eta}",
              end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar:
            print(file=sys.stderr, flush=True)
            self.bar = False


class _Collector:
    """The driver's side of a sweep: records in memory as runs finish, the table rewritten
    from them, failures and placements noted. Backends call it from any thread."""

    def __init__(self, table, points: list[dict], progress: _Progress):
        self.table, self.points, self.progress = table, points, progress
        self.lock = threading.Lock()
        self.records: dict[str, dict] = {}
        for p, done in zip(points, json.loads(table.records_json())):
            if done is not None:
                self.records[p["name"]] = done
        self.failed: dict[str, str] = {}
        self.ran: list[str] = []
        self.placement: dict[str, dict] = {}

    def finish(self, point: dict, record_json: str, where: dict) -> None:
        record = json.loads(record_json)
        with self.lock:
            self.table.add(point["index"], record_json)
            self.records[point["name"]] = record
            self.ran.append(point["name"])
            self.placement[point["name"]] = where
            self.table.write()
            node = f" on node {where['node'][:8]}" if "node" in where else ""
            self.progress.finished(point["name"], record["seconds"], node)

    def finished_on_disk(self, out: Path, point: dict, where: dict) -> bool:
        """Records ``point`` if its ``metrics.json`` exists. A run is finished once that is
        written (whole), whatever happens to its process after: a Ctrl-C or a cancel landing
        between the write and the process's exit must not drop it from the table."""
        metrics = out / "runs" / point["name"] / "metrics.json"
        try:
            record_json = metrics.read_text()
        except FileNotFoundError:
            return False
        self.finish(point, record_json, where)
        return True

    def fail(self, point: dict, reason: str) -> None:
        with self.lock:
            self.failed[point["name"]] = reason
            self.progress.failed += 1
            self.progress.say(f"failed {point['name']}: {reason}")


def sweep(spec: Any, *, out: str | os.PathLike | None = None, backend: str = "local",
          address: str | None = None, workers: int | None = None, cpus_per_run: int = 1,
          retries: int = 2, progress: bool = True) -> SweepResult:
    """Runs every point of ``spec`` (a TOML file or a dict) not yet finished under ``out``
    (default ``sweeps/<name>``; on a cluster, a directory every node reaches), with
    ``cpus_per_run`` engine threads each: ``workers`` at a time on the ``local`` backend
    (default: CPUs / ``cpus_per_run``), as Ray tasks of ``cpus_per_run`` CPUs on the ``ray``
    backend (``workers`` then caps the tasks in flight, default none). See the module
    documentation."""
    if backend not in BACKENDS:
        raise ConfigError(f"sweep: backend = {backend!r}: expected one of {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ConfigError(f"sweep: address = {address!r} is for backend = 'ray', "
                          f"not {backend!r}")
    if address is not None and not isinstance(address, str):
        raise TypeError(f"sweep: address = {address!r}: expected a string ('auto', 'local' "
                        "or host:port)")
    if backend == "ray":
        _ray()  # named before any output is made
    cpus_per_run = _check_count("cpus_per_run", cpus_per_run, 1)
    retries = _check_count("retries", retries, 0)
    if workers is None and backend == "local":
        workers = max(1, (os.cpu_count() or 1) // cpus_per_run)
    if workers is not None:
        workers = _check_count("workers", workers, 1)
    source, tables = _spec(spec)
    spec_json = json.dumps(tables)
    plan = _rfx.Sweep(source, spec_json)
    points = json.loads(plan.points_json())
    # Workers elsewhere (another process, another node) must find the same directory.
    out = (Path(out) if out is not None else Path("sweeps") / plan.name).absolute()
    # The output is checked (and the table written) before the first run.
    table = plan.table(out)
    table.write()
    (out / "sweep.json").write_text(json.dumps({"source": source, "spec": tables}, indent=1))
    bar = _Progress(plan.name, len(points), table.finished, progress)
    got = _Collector(table, points, bar)
    todo = [p for p in points if p["name"] not in got.records]
    where = (f"{min(workers, max(1, len(todo)))} worker(s)" if backend == "local"
             else f"Ray ({address or 'default address'})")
    bar.say(f"sweep {plan.name}: {len(points)} runs, {len(got.records)} finished, "
            f"{len(todo)} to run on {where} → {out}")
    run = _run_local if backend == "local" else _run_ray
    try:
        if todo:
            run(source, spec_json, out, todo, got, workers=workers, cpus=cpus_per_run,
                retries=retries, address=address)
    except KeyboardInterrupt:
        with got.lock:
            table.write()
            _write_parquet(out)
        bar.close()
        print(f"sweep {plan.name} interrupted: {len(got.records)} of {len(points)} runs "
              f"finished, kept in {out}; run it again to finish the rest", file=sys.stderr)
        raise
    path = table.write()
    _write_parquet(out)
    bar.close()
    bar.say(f"sweep {plan.name}: {len(got.records)} of {len(points)} finished"
            + (f", {len(got.failed)} failed" if got.failed else "") + f"; table {path}")
    return SweepResult(name=plan.name, out=out, points=points, records=got.records,
                       failed=got.failed, table=Path(path), ran=got.ran,
                       placement=got.placement)


def _write_parquet(out: Path) -> None:
    """``results.parquet`` beside ``results.csv`` (the same frame ``to_pandas()`` reads),
    when pandas and pyarrow are installed."""
    try:
        import pandas as pd
        import pyarrow  # noqa: F401
    except ImportError:
        return
    tmp = out / "results.parquet.part"
    pd.read_csv(out / "results.csv").to_parquet(tmp, index=False)
    os.replace(tmp, out / "results.parquet")


def _status(code: int) -> str:
    if code < 0:
        try:
            return f"signal {signal.Signals(-code).name}"
        except ValueError:
            return f"signal {-code}"
    return f"exit status {code}"


def _last_line(err: str, fallback: str) -> str:
    return err.strip().splitlines()[-1] if err.strip() else fallback


def _here() -> dict:
    return {"host": socket.gethostname(), "pid": os.getpid()}


# --- local: a process per run ---------------------------------------------------------------

def _run_local(source: str, spec_json: str, out: Path, todo: list[dict], got: _Collector, *,
               workers: int, cpus: int, retries: int, address: str | None) -> None:
    stopping = threading.Event()
    running: dict[str, subprocess.Popen] = {}
    lock = threading.Lock()

    def one(point: dict) -> None:
        attempts = 0
        while not stopping.is_set():
            attempts += 1
            began = time.monotonic()
            code, err, pid = _run_worker(out, point, cpus, running, lock, stopping)
            where = {"host": socket.gethostname(), "pid": pid,
                     "wall": time.monotonic() - began}
            if got.finished_on_disk(out, point, where):
                return
            if stopping.is_set():
                return
            if code == RUN_FAILED or attempts > retries:
                reason = _last_line(err, _status(code))
                if code != RUN_FAILED:
                    reason = f"worker died {attempts} times (last: {_status(code)}); {reason}"
                got.fail(point, reason)
                return
            got.progress.say(f"retrying {point['name']}: its worker died ({_status(code)}), "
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
        raise
    pool.shutdown(wait=True)


def _run_worker(out: Path, point: dict, threads: int, running: dict, lock, stopping):
    """One attempt at ``point`` in its own process: its exit status, standard error and
    process id."""
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    with lock:
        if stopping.is_set():
            return 1, "", None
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
    return proc.returncode, err, proc.pid


def _run_point(plan, out: Path, index: int, name: str) -> str:
    """Runs one point in this process (a local worker or a Ray task): its record as JSON
    text. Writes the process id first, for whoever must stop it (a test kills it mid-run)."""
    point_dir = out / "runs" / name
    point_dir.mkdir(parents=True, exist_ok=True)
    (point_dir / "worker.pid").write_text(str(os.getpid()))
    record_json, _ = plan.run(index, out)
    return record_json


def _worker(out: str, index: int) -> int:
    """Runs point ``index`` of the sweep recorded in ``out/sweep.json``."""
    from rfx.errors import RfxError

    root = Path(out)
    saved = json.loads((root / "sweep.json").read_text())
    try:
        plan = _rfx.Sweep(saved["source"], json.dumps(saved["spec"]))
        name = json.loads(plan.points_json())[index]["name"]
        _run_point(plan, root, index, name)
    except KeyboardInterrupt:
        return 130
    except RfxError as e:
        print(f"{type(e).__name__}: {e}", file=sys.stderr)
        return RUN_FAILED
    return 0


# --- ray: a task per run --------------------------------------------------------------------

def _ray():
    try:
        import ray
    except ImportError:
        raise ConfigError("sweep: backend = 'ray' needs Ray: pip install 'rfx[ray]' "
                          "(or pip install ray) on the driver and on every node") from None
    return ray


def connect_ray(address: str | None, cpus: int | None) -> Callable[[], None]:
    """Connects to Ray at ``address`` unless this process already is; ``cpus`` sizes a new
    local instance. Returns what undoes it (nothing when the caller had connected)."""
    ray = _ray()
    if ray.is_initialized():
        return lambda: None
    options: dict[str, Any] = {"address": address, "include_dashboard": False}
    if address == "local" and cpus is not None:
        options["num_cpus"] = cpus
    try:
        ray.init(**options)
    except ConnectionError as e:
        raise ConfigError(f"sweep: no Ray cluster at address = {address!r}: {e}") from None
    return ray.shutdown


def _ray_task(source: str, spec_json: str, out: str, index: int, name: str):
    """One point as a Ray task: its record (or the run's own error) and where it ran."""
    import ray

    from rfx.errors import RfxError

    where = dict(_here(), node=ray.get_runtime_context().get_node_id())
    try:
        plan = _rfx.Sweep(source, spec_json)
        return _run_point(plan, Path(out), index, name), None, where
    except RfxError as e:
        return None, f"{type(e).__name__}: {e}", where


def _run_ray(source: str, spec_json: str, out: Path, todo: list[dict], got: _Collector, *,
             workers: int | None, cpus: int, retries: int, address: str | None) -> None:
    ray = _ray()
    disconnect = connect_ray(address, None if workers is None else workers * cpus)
    try:
        task = ray.remote(_ray_task).options(
            num_cpus=cpus,
            # A dead worker or node is retried by Ray; a run's own error is a result.
            max_retries=retries, retry_exceptions=False,
            runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(cpus)}},
        )
        queue = collections.deque(todo)
        pending: dict[Any, dict] = {}

        submitted: dict[str, float] = {}

        def submit():
            while queue and (workers is None or len(pending) < workers):
                p = queue.popleft()
                submitted[p["name"]] = time.monotonic()
                pending[task.remote(source, spec_json, str(out), p["index"], p["name"])] = p

        def collect(refs):
            for ref in refs:
                point = pending.pop(ref)
                try:
                    record_json, error, where = ray.get(ref)
                except ray.exceptions.TaskCancelledError:
                    got.finished_on_disk(out, point, {"wall": time.monotonic()
                                                      - submitted[point["name"]]})
                    continue
                except ray.exceptions.RayError as e:
                    if got.finished_on_disk(out, point, {"wall": time.monotonic()
                                                         - submitted[point["name"]]}):
                        continue
                    first = str(e).strip().splitlines()[0] if str(e).strip() else ""
                    got.fail(point, f"{type(e).__name__} after {retries + 1} attempt(s): "
                                    f"{first}")
                    continue
                if error is not None:
                    got.fail(point, error)
                else:
                    where["wall"] = time.monotonic() - submitted[point["name"]]
                    got.finish(point, record_json, where)

        submit()
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
                collect(done)
                submit()
        except KeyboardInterrupt:
            queue.clear()
            # Queued tasks are dropped, running ones interrupted: each ends its log as
            # interrupted, and a run that finished meanwhile is kept.
            for ref in list(pending):
                ray.cancel(ref)
            while pending:
                try:
                    done, _ = ray.wait(list(pending), num_returns=len(pending), timeout=30)
                    if not done:
                        break
                    collect(done)
                except KeyboardInterrupt:
                    for ref in list(pending):
                        ray.cancel(ref, force=True)
            raise
    finally:
        disconnect()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rfx.sweep",
        description="Run every point of a sweep file not yet finished under --out.")
    parser.add_argument("file", help="the sweep (TOML)")
    parser.add_argument("index", nargs="?", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--out", help="the output directory (default sweeps/<name>)")
    parser.add_argument("--backend", default="local", choices=BACKENDS)
    parser.add_argument("--address", help="Ray: 'auto', 'local' or host:port "
                                          "(default: Ray's own lookup)")
    parser.add_argument("--workers", type=int,
                        help="runs at a time (local default: CPUs / cpus; Ray: no cap)")
    parser.add_argument("--cpus-per-run", type=int, default=1)
    parser.add_argument("--retries", type=int, default=2)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return _worker(args.file, args.index)
    try:
        result = sweep(args.file, out=args.out, backend=args.backend, address=args.address,
                       workers=args.workers, cpus_per_run=args.cpus_per_run,
                       retries=args.retries)
    except KeyboardInterrupt:
        return 130
    except (ConfigError, TypeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 1 if result.failed else 0
