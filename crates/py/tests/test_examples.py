"""The Python examples run and print their summary lines."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples" / "python"


def run(script, *args, cwd):
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--quick", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()


def test_explore_pendulum(tmp_path):
    lines = run("explore_pendulum.py", "--episodes", "3", "--steps", "40", cwd=tmp_path)
    assert len([l for l in lines if l.startswith("episode")]) == 3
    assert lines[-1].startswith("summary: max sigma fell from")


def test_gymnasium_env(tmp_path):
    lines = run("gymnasium_env.py", "--episodes", "2", "--steps", "40", cwd=tmp_path)
    assert lines[-1].startswith("summary: Pendulum-v1 explored for 2 episodes")


def test_compare_and_plot(tmp_path):
    pytest.importorskip("matplotlib")
    lines = run(
        "compare_and_plot.py",
        "--strategies", "orx,random", "--seeds", "2", "--episodes", "2", "--steps", "30",
        "--processes", "2", "--out", str(tmp_path / "figs"),
        cwd=tmp_path,
    )
    assert lines[-1].startswith("summary: 4 runs; wrote")
    assert (tmp_path / "figs" / "uncertainty.png").stat().st_size > 10_000
    assert len(list((tmp_path / "figs" / "runs").glob("*.mcap"))) == 4
