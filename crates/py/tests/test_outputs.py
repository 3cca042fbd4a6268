"""Run logs from Python: bad log paths are refused before the run, nothing is overwritten,
and runs started at once in separate processes each keep their own valid log."""

import subprocess
import sys

import pytest

import rfx

QUICK = dict(
    episodes=2,
    steps=20,
    zero_shot_every=0,
    progress=False,
    config={
        "model": {"ensemble": {"hidden": [8], "epochs": 2}},
        "mpc": {"icem": {"horizon": 4, "population": 12, "elites": 3, "iterations": 1}},
    },
)


def test_a_directory_is_refused_as_a_log_before_the_run(tmp_path):
    with pytest.raises(rfx.LogError, match="is a directory"):
        rfx.explore(env="pendulum", log=tmp_path, **QUICK)
    assert list(tmp_path.iterdir()) == []


def test_an_existing_file_is_never_overwritten(tmp_path):
    log = tmp_path / "mine.mcap"
    log.write_bytes(b"my own notes")
    with pytest.raises(rfx.LogError, match="already there"):
        rfx.explore(env="pendulum", log=log, **QUICK)
    assert log.read_bytes() == b"my own notes"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.mcap"]


def test_processes_racing_for_one_log_name_never_share_a_file(tmp_path):
    # Four interpreters asking for the same path at once: exactly one run writes it, the
    # others are refused before their first step and leave nothing behind.
    log = tmp_path / "shared.mcap"
    script = (
        "import sys, rfx\n"
        f"kw = {QUICK!r}\n"
        "try:\n"
        "    rfx.explore(env='pendulum', log=sys.argv[1], **kw)\n"
        "except rfx.LogError as e:\n"
        "    print('refused:', e)\n"
        "    sys.exit(3)\n"
    )
    procs = [
        subprocess.Popen([sys.executable, "-c", script, str(log)], stdout=subprocess.PIPE, text=True)
        for _ in range(4)
    ]
    codes = [p.wait() for p in procs]
    outputs = [p.stdout.read() for p in procs]
    assert codes.count(0) >= 1, outputs
    assert set(codes) <= {0, 3}, outputs
    for code, out in zip(codes, outputs):
        if code == 3:
            assert "already there" in out, out
    # However the race went, every file is a finished, valid log of its own: the path asked
    # for, or (if a run was reserved while another published) a suffixed name beside it.
    files = sorted(tmp_path.iterdir())
    assert len(files) == codes.count(0), (files, outputs)
    assert files[0].name == "shared.mcap"
    for path in files:
        assert path.name == "shared.mcap" or path.name.startswith("shared-")
        run = rfx.logs.load(path)
        assert run.messages("/run/end")[-1]["status"] == "completed"
        assert len(run.messages("/metrics")) == 2


def test_compare_refuses_one_log_path_for_many_runs(tmp_path):
    with pytest.raises(TypeError, match="log_dir"):
        rfx.compare(env="pendulum", strategies=["random"], seeds=2, log=tmp_path / "one.mcap")
    assert list(tmp_path.iterdir()) == []
