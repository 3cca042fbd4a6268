"""The metrics of short fixed-seed runs, printed so that two builds can be compared bit for bit.

    python scripts/fixed_seed_metrics.py > now.txt          # release CLI + the rfx in this Python
    python scripts/fixed_seed_metrics.py --check results/fixed_seed_metrics.txt

Runs, each with fixed seeds: `rfx explore` on the pendulum with each model, `rfx compare` of two
strategies over two seeds on the cart-pole, `rfx robust noise` on a small φ table, and a
Python `rfx.explore`. Every float is printed with `repr` (the shortest string that reads back
to the same double), so equal text means equal bits. Wall-clock fields are dropped.

Needs `cargo build --release --bin rfx` and, for the Python run, `import rfx` (the test
command's `.venv`). Bits are a property of one machine: another CPU may take other SIMD paths.
"""

from __future__ import annotations

import argparse
import difflib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

ROBUST_NOISE = """
noise_levels = [0.0, 0.5]
eval_episodes = 3
noise_reference_episodes = 2
[search]
iterations = 3
episodes = 2
"""


def strip(value):
    """`value` without wall-clock fields, floats as repr."""
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if not k.endswith("seconds")}
    if isinstance(value, list):
        return [strip(v) for v in value]
    if isinstance(value, float):
        return repr(value)
    return value


def lines(name: str, value) -> list[str]:
    return [f"{name}: {json.dumps(strip(value), sort_keys=True, ensure_ascii=False)}"]


def cli(binary: Path, args: list[str], tmp: Path) -> None:
    subprocess.run([str(binary), *args], check=True, cwd=tmp, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)


def episodes_of(path: Path) -> list:
    return [run["episodes"] for run in json.loads(path.read_text())]


def collect(binary: Path, python: bool) -> list[str]:
    out: list[str] = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for model in ("gp", "sparse-gp", "ensemble"):
            cli(binary, ["explore", "--env", "pendulum", "--model", model, "--episodes", "3",
                         "--steps", "40", "--seed", "1", "--no-log", "--out", "e.json"], tmp)
            out += lines(f"explore pendulum {model} seed 1", episodes_of(tmp / "e.json"))
        cli(binary, ["compare", "--env", "cartpole", "--strategies", "orx,random", "--seeds",
                     "2", "--episodes", "2", "--steps", "30", "--zero-shot-every", "1",
                     "--no-log", "--out", "c.json"], tmp)
        for i, eps in enumerate(episodes_of(tmp / "c.json")):
            out += lines(f"compare cartpole run {i}", eps)
        (tmp / "noise.toml").write_text(ROBUST_NOISE)
        cli(binary, ["robust", "noise", "--config", "noise.toml", "--methods", "ars",
                     "--seeds", "1", "--out", "n.json"], tmp)
        out += lines("robust noise ars seed 0", json.loads((tmp / "n.json").read_text()))
    if python:
        import rfx

        r = rfx.explore(env="pendulum", strategy="orx", episodes=3, steps=40, seed=2,
                        progress=False)
        out += lines("python rfx.explore pendulum orx seed 2", r.episodes)
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rfx", type=Path, default=ROOT / "target" / "release" / "rfx")
    p.add_argument("--no-python", action="store_true", help="skip the Python run")
    p.add_argument("--check", type=Path, help="compare with this earlier output; exit 1 if it differs")
    a = p.parse_args()
    now = collect(a.rfx, not a.no_python)
    if a.check is None:
        print("\n".join(now))
        return 0
    before = a.check.read_text().splitlines()
    if not a.no_python or len(before) == len(now):
        expected = before
    else:
        expected = [line for line in before if not line.startswith("python ")]
    diff = list(difflib.unified_diff(expected, now, "before", "now", lineterm="", n=0))
    if diff:
        print("\n".join(diff))
        print(f"fixed-seed metrics differ from {a.check}")
        return 1
    print(f"fixed-seed metrics: {len(now)} lines equal to {a.check}, bit for bit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
