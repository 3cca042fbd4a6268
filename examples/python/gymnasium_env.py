"""Explore a Gymnasium environment rfx knows nothing about: Gymnasium's own Pendulum-v1.

    python examples/python/gymnasium_env.py --env Pendulum-v1 --episodes 5

The Rust explorer drives the Python environment step by step. The uncertainty, and the
model's error against the truth, are measured on 2000 transitions that a separate instance of
the environment visits under seeded random actions (rfx.explore's default evaluation set).
Any environment with a bounded continuous Box action space works (try
MountainCarContinuous-v0).
"""

import argparse
import time

import gymnasium as gym

import rfx


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--strategy", default="opax")
    parser.add_argument("--log", default=None)
    parser.add_argument("--quick", action="store_true", help="a tiny planner, for smoke tests")
    args = parser.parse_args()

    options = {}
    if args.quick:
        options["mpc"] = {"icem": {"horizon": 5, "population": 20, "elites": 4, "iterations": 1}}
    env = gym.make(args.env)
    start = time.perf_counter()
    result = rfx.explore(
        env=env,
        strategy=args.strategy,
        episodes=args.episodes,
        steps=args.steps,
        log=args.log,
        progress=False,
        **options,
    )
    seconds = time.perf_counter() - start
    last = result.episodes[-1]
    steps = last["train_size"] + last["holdout_size"]
    # The error is there when the default set has its truth (the environment has a spec).
    measured = "eval" in result.error_set_names()
    errors = result.model_error("eval") if measured else [float("nan")] * len(result.episodes)
    for episode, sigma, error in zip(result.episode(), result.max_sigma("eval"), errors):
        print(f"episode {episode:3d}: max sigma {sigma:.4f}, mean error {error:.4f}")
    print(
        f"summary: {args.env} explored for {len(result.episodes)} episodes "
        f"({steps} steps, {steps / seconds:.0f} steps/s), "
        f"final max sigma {result.max_sigma('eval')[-1]:.4f}, "
        f"final mean error {errors[-1]:.4f}"
    )


if __name__ == "__main__":
    main()
