"""Steps per second of rfx's simulators against Gymnasium's, measured in one run.

    bash bench/setup.sh && bench/.venv/bin/python bench/sim_vs_gymnasium.py

Gymnasium is timed on a plain Python loop calling ``env.step`` with a constant action (the
cheapest loop a user can write), both through ``gym.make`` (with its default wrappers) and on
the unwrapped environment; rfx is timed by ``rfx simulate`` (release build), whose loop also
draws a random action and evaluates both task rewards each step. Rounds alternate between the
two tools and the median of each is reported.
"""

import argparse
import re
import statistics
import subprocess
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RFX = ROOT / "target" / "release" / "rfx"


def gym_rate(env_id: str, steps: int, unwrapped: bool) -> float:
    env = gym.make(env_id)
    target = env.unwrapped if unwrapped else env
    env.reset(seed=0)
    action = np.array([0.3], dtype=np.float32) if env_id.startswith("Pendulum") else 1
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = target.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def rfx_rate(env: str, steps: int) -> float:
    out = subprocess.run(
        [str(RFX), "simulate", "--env", env, "--steps", str(steps), "--policy", "random"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    match = re.search(r"speed\s+(\d+) steps/s", out)
    if not match:
        raise RuntimeError(f"no speed line in rfx output:\n{out}")
    return float(match.group(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    if not RFX.exists():
        raise SystemExit(f"{RFX} is missing: run bash bench/setup.sh first")
    pairs = [("pendulum", "Pendulum-v1"), ("cartpole", "CartPole-v1")]
    print(f"gymnasium {gym.__version__}, {args.steps} steps x {args.rounds} rounds (median)")
    print(f"{'system':<10} {'rfx':>10} {'gym.make':>10} {'unwrapped':>10} {'ratio':>7} {'ratio(unwr.)':>12}")
    for ours, theirs in pairs:
        r, g, u = [], [], []
        for _ in range(args.rounds):
            r.append(rfx_rate(ours, args.steps))
            g.append(gym_rate(theirs, args.steps, unwrapped=False))
            u.append(gym_rate(theirs, args.steps, unwrapped=True))
        r, g, u = statistics.median(r), statistics.median(g), statistics.median(u)
        print(f"{ours:<10} {r:>10.0f} {g:>10.0f} {u:>10.0f} {r / g:>6.2f}x {r / u:>11.2f}x")


if __name__ == "__main__":
    main()
