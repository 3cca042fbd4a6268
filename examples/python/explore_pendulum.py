"""Explore the built-in pendulum with OpAX and watch the model's uncertainty fall.

    python examples/python/explore_pendulum.py --episodes 10 --log runs/py_opax.mcap

Prints one line per episode and a summary line; the log opens in Foxglove, `rfx inspect`
or `rfx.logs.load`.
"""

import argparse

import rfx


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--strategy", default="opax")
    parser.add_argument("--log", default=None, help="write the MCAP run log here")
    parser.add_argument("--quick", action="store_true", help="a tiny planner, for smoke tests")
    args = parser.parse_args()

    options = {}
    if args.quick:
        options["mpc"] = {"icem": {"horizon": 5, "population": 20, "elites": 4, "iterations": 1}}
    result = rfx.explore(
        env="pendulum",
        strategy=args.strategy,
        model="ensemble",
        episodes=args.episodes,
        steps=args.steps,
        seed=args.seed,
        log=args.log,
        progress=False,
        zero_shot_every=0 if args.quick else 5,
        **options,
    )
    for episode, sigma in zip(result.episode(), result.max_sigma("reference")):
        print(f"episode {episode:3d}: max sigma on the reference set {sigma:.4f}")
    first, last = result.max_sigma("reference")[[0, -1]]
    print(f"summary: max sigma fell from {first:.4f} to {last:.4f} in {result.seconds:.1f} s")


if __name__ == "__main__":
    main()
