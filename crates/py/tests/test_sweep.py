"""rfx.sweep: a grid of runs in worker processes, resumed from disk, workers retried."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

import rfx

# Seconds-long pendulum runs.
SETTINGS = {"episodes": 2, "steps": 20, "zero_shot_every": 0,
            "model": {"ensemble": {"epochs": 2, "hidden": [16]}}}


def spec(**axes):
    return {"sweep": {"name": "t"}, "settings": SETTINGS,
            "axes": axes or {"strategy": ["opax", "random"], "seeds": 2}}


def without_seconds(value):
    if isinstance(value, dict):
        return {k: without_seconds(v) for k, v in value.items() if not k.endswith("seconds")}
    if isinstance(value, list):
        return [without_seconds(v) for v in value]
    return value


def test_every_point_runs_once_in_its_directory_and_a_rerun_runs_only_the_missing(tmp_path):
    out = tmp_path / "s"
    result = rfx.sweep(spec(), out=out, workers=2, progress=False)
    names = ["pendulum-opax-ensemble-s0", "pendulum-opax-ensemble-s1",
             "pendulum-random-ensemble-s0", "pendulum-random-ensemble-s1"]
    assert result.finished == names and sorted(result.ran) == names and not result.failed
    for name in names:
        assert (out / "runs" / name / "run.mcap").is_file()
    df = result.to_pandas()
    assert list(df["point"].unique()) == names
    assert set(df["strategy"]) == {"opax", "random"}
    # Each run is the run rfx.explore makes with the same settings, bit for bit.
    direct = rfx.explore(config=SETTINGS, strategy="random", seed=1, progress=False, log=None)
    assert without_seconds(result.records[names[3]]["episodes"]) == without_seconds(
        direct.episodes)
    # Where each ran, and the driver's time around each run's own.
    for name in names:
        where = result.placement[name]
        assert where["pid"] > 0 and where["wall"] >= result.records[name]["seconds"]
    # The comparison figure from the finished runs' logs.
    figure = tmp_path / "sigma.png"
    result.plot(figure)
    assert figure.stat().st_size > 0
    # Started again: nothing runs. With one point's metrics gone, only that one runs, to
    # the same bits.
    assert rfx.sweep(spec(), out=out, workers=2, progress=False).ran == []
    before = result.records[names[1]]
    os.remove(out / "runs" / names[1] / "metrics.json")
    again = rfx.sweep(spec(), out=out, workers=2, progress=False)
    assert again.ran == [names[1]]
    assert without_seconds(again.records[names[1]]) == without_seconds(before)


# One point long enough to be killed mid-run.
LONG_POINT = "pendulum-opax-ensemble-s5"


def long_spec():
    # About 2 s of run on a quiet 2-core machine (4 episodes of 60 steps took 0.4 s, less than
    # the killer waited, so the kill could land after the run had finished).
    long = spec(seeds=[5])
    long["settings"] = dict(SETTINGS, episodes=6, steps=150)
    return long


def killing_once(out, name):
    """A started thread that SIGKILLs the worker running ``name`` under ``out`` once, as soon
    as its run has begun its log; join it, then read its list of the pid killed. It kills only
    a run that has not finished (no ``metrics.json`` yet), so an empty list means the run was
    too quick for the test, not that it survived a kill."""
    killed = []

    def kill_once():
        point = out / "runs" / name
        pid_file, log = point / "worker.pid", point / "run.mcap.part"
        # Not a fixed delay: on a loaded machine a worker can take longer than any delay to
        # import and open its log, and a kill before that leaves no log to keep.
        deadline = time.monotonic() + 120
        while not (pid_file.exists() and log.exists()) and time.monotonic() < deadline:
            time.sleep(0.01)
        pid = int(pid_file.read_text())
        if (point / "metrics.json").exists():
            return
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    killer = threading.Thread(target=kill_once)
    killer.start()
    return killer, killed


def test_a_killed_worker_is_retried_and_its_metrics_equal_an_undisturbed_run(tmp_path):
    long, name, out = long_spec(), LONG_POINT, tmp_path / "killed"
    killer, killed = killing_once(out, name)
    result = rfx.sweep(long, out=out, workers=1, retries=2, progress=False)
    killer.join()
    assert killed and result.finished == [name] and not result.failed
    # The killed attempt's log (still being written: `.part`) is kept beside the finished one.
    assert (out / "runs" / name / "run.attempt1.mcap.part").is_file()
    calm = rfx.sweep(long, out=tmp_path / "calm", workers=1, progress=False)
    assert without_seconds(result.records[name]) == without_seconds(calm.records[name])


def test_a_worker_that_keeps_dying_is_reported_and_the_rest_completes(tmp_path, monkeypatch):
    import rfx._sweep as s

    real = s._run_worker

    def dying(out, point, threads, running, lock, stopping):
        if point["name"].endswith("s1"):
            return -signal.SIGKILL, "", None
        return real(out, point, threads, running, lock, stopping)

    monkeypatch.setattr(s, "_run_worker", dying)
    result = rfx.sweep(spec(seeds=2), out=tmp_path / "d", workers=2, retries=1, progress=False)
    assert result.finished == ["pendulum-opax-ensemble-s0"]
    assert "died 2 times" in result.failed["pendulum-opax-ensemble-s1"]


def test_a_run_whose_process_dies_after_writing_its_metrics_is_finished(tmp_path, monkeypatch):
    # A Ctrl-C (or a kill) landing between the metrics' write and the process's exit: the
    # run is done and must be in the table, not retried or reported as failed.
    import rfx._sweep as s

    real = s._run_worker

    def dies_at_exit(out, point, threads, running, lock, stopping):
        code, err, pid = real(out, point, threads, running, lock, stopping)
        return (130 if code == 0 else code), err, pid

    monkeypatch.setattr(s, "_run_worker", dies_at_exit)
    out = tmp_path / "late"
    result = rfx.sweep(spec(seeds=1), out=out, workers=1, retries=0, progress=False)
    name = "pendulum-opax-ensemble-s0"
    assert result.finished == [name] and result.ran == [name] and not result.failed
    rows = (out / "results.csv").read_text().splitlines()[1:]
    assert {row.split(",")[0] for row in rows} == {name}


def test_ctrl_c_stops_the_sweep_and_keeps_every_finished_run(tmp_path, ctrl_c):
    grid = spec(seeds=4)
    grid["settings"] = dict(SETTINGS, episodes=3, steps=40)
    out = tmp_path / "c"
    with ctrl_c(), pytest.raises(KeyboardInterrupt):
        rfx.sweep(grid, out=out, workers=1, progress=False)
    names = [f"pendulum-opax-ensemble-s{i}" for i in range(4)]
    done = [n for n in names if (out / "runs" / n / "metrics.json").exists()]
    assert len(done) < 4
    # The table holds exactly the finished runs; started again, only the rest run.
    table = (out / "results.csv").read_text().splitlines()[1:]
    assert sorted({row.split(",")[0] for row in table}) == done
    again = rfx.sweep(grid, out=out, workers=1, progress=False)
    assert again.ran == [n for n in names if n not in done]
    assert again.finished == names


def test_bad_sweeps_are_refused_naming_the_axis_before_anything_runs(tmp_path):
    out = tmp_path / "bad"
    with pytest.raises(rfx.ConfigError, match="axis `mpc.icem.horizn`"):
        rfx.sweep(spec(**{"mpc.icem.horizn": [5]}), out=out)
    with pytest.raises(rfx.ConfigError, match=r"axis `strategy` = \[\]"):
        rfx.sweep(spec(strategy=[]), out=out)
    with pytest.raises(TypeError, match="axis `mpc.icem.horizon` = \"long\""):
        rfx.sweep(spec(**{"mpc.icem.horizon": [5, "long"]}), out=out)
    assert not out.exists()
    with pytest.raises(rfx.ConfigError, match="workers = 0"):
        rfx.sweep(spec(), out=out, workers=0)
    with pytest.raises(rfx.ConfigError, match="backend = 'slurm'"):
        rfx.sweep(spec(), out=out, backend="slurm")
    (tmp_path / "file").write_text("x")
    with pytest.raises(OSError, match="is a file"):
        rfx.sweep(spec(), out=tmp_path / "file")


def test_the_shell_entry_point_runs_a_sweep_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        '[sweep]\nname = "shell"\n[settings]\nepisodes = 2\nsteps = 20\nzero_shot_every = 0\n'
        '[settings.model.ensemble]\nepochs = 2\nhidden = [16]\n[axes]\nseeds = [0]\n')
    out = tmp_path / "o"
    p = subprocess.run([sys.executable, "-m", "rfx.sweep", str(f), "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "sweep shell: 1 runs, 0 finished, 1 to run" in p.stderr
    assert (out / "results.csv").read_text().startswith("point,")
    saved = json.loads((out / "sweep.json").read_text())
    assert saved["spec"]["axes"] == {"seeds": [0]}
