"""The Python API's overhead over the same run from Rust, and the Gymnasium adapter's speed.

    cargo build --release
    .venv/bin/maturin develop --release -m crates/py/Cargo.toml
    RAYON_NUM_THREADS=1 .venv/bin/python bench/python_overhead.py

1. `rfx.explore` against `rfx explore` (the release CLI) with the same settings, no log, no
   zero-shot tasks; each timed `--repeats` times, alternating, best of each reported.
2. Steps per second through the Gymnasium adapter: Gymnasium's Pendulum-v1 explored by
   `rfx.explore` (strategy `random`: no planning, so the stepping and the per-episode fit are
   what is timed) against the built-in pendulum with the same settings, and a bare Python
   loop over `env.step` for scale.
"""

import argparse
import json
import os
import subprocess
import tempfile
import time
import tomllib
from pathlib import Path

import gymnasium as gym
import numpy as np

import rfx

ROOT = Path(__file__).resolve().parents[1]


def cli_seconds(binary: Path, config: Path) -> float:
    start = time.perf_counter()
    subprocess.run(
        [str(binary), "explore", "--config", str(config), "--no-log"],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return time.perf_counter() - start


def py_seconds(settings: dict) -> float:
    start = time.perf_counter()
    rfx.explore(env="pendulum", progress=False, config=settings)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--binary", default=str(ROOT / "target" / "release" / "rfx"))
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        # The CLI's own settings, printed and read back: both sides run exactly these.
        config = Path(tmp) / "settings.toml"
        with config.open("w") as f:
            subprocess.run(
                [args.binary, "explore", "--episodes", str(args.episodes),
                 "--zero-shot-every", "0", "--print-config"],
                check=True,
                stdout=f,
            )
        settings = tomllib.loads(config.read_text())
        assert rfx.explorer_config("pendulum", **settings) == rfx.explorer_config(
            "pendulum", **json.loads(json.dumps(settings))
        )
        cli, py = [], []
        for _ in range(args.repeats):
            cli.append(cli_seconds(Path(args.binary), config))
            py.append(py_seconds(settings))
    print(f"threads: RAYON_NUM_THREADS={os.environ.get('RAYON_NUM_THREADS', 'all')}")
    print(f"explore, {args.episodes} episodes x 200 steps, pendulum, ensemble, opax:")
    print(f"  rfx CLI      best {min(cli):7.2f} s  (runs: {', '.join(f'{t:.2f}' for t in cli)})")
    print(f"  rfx.explore  best {min(py):7.2f} s  (runs: {', '.join(f'{t:.2f}' for t in py)})")
    print(f"  overhead {100 * (min(py) / min(cli) - 1):+.1f} %")

    quick = dict(strategy="random", episodes=5, steps=200, zero_shot_every=0, progress=False)
    steps = 5 * 200

    def stepping(env) -> tuple[float, float]:
        """(whole run, run minus fitting and planning) in seconds."""
        t = time.perf_counter()
        r = rfx.explore(env=env, **quick)
        total = time.perf_counter() - t
        busy = sum(m["fit_seconds"] + m["plan_seconds"] for m in r.episodes)
        return total, total - busy

    gym_s, gym_step_s = stepping("Pendulum-v1")
    builtin_s, builtin_step_s = stepping("pendulum")
    env = gym.make("Pendulum-v1")
    env.reset(seed=0)
    a = np.zeros(1, dtype=np.float32)
    n = 20_000
    t = time.perf_counter()
    for i in range(n):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    loop_s = time.perf_counter() - t
    print("random exploration, 5 episodes x 200 steps; steps/s of the run, and of the run")
    print("minus fitting and planning (stepping, logging-free event handling, σ on the sets):")
    print(f"  Gymnasium Pendulum-v1 via the adapter  {steps / gym_s:8.0f} /s  "
          f"{steps / gym_step_s:8.0f} /s")
    print(f"  built-in pendulum                      {steps / builtin_s:8.0f} /s  "
          f"{steps / builtin_step_s:8.0f} /s")
    print(f"  bare Python loop over Pendulum-v1.step {n / loop_s:8.0f} /s")
    print(json.dumps({"cli_s": min(cli), "py_s": min(py), "gym_s": gym_s, "gym_stepping_s": gym_step_s,
                      "builtin_s": builtin_s, "builtin_stepping_s": builtin_step_s,
                      "loop_steps_per_s": n / loop_s}))


if __name__ == "__main__":
    main()
