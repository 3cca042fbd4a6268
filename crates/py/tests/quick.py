"""Settings of the tests' small runs: a short planner and few steps keep each to a few seconds,
and ``small_ensemble`` a 3 × 2×32 ensemble trained for 20 epochs."""


def quick(episodes: int = 3, steps: int = 40, small_ensemble: bool = True) -> dict:
    settings = dict(
        episodes=episodes,
        steps=steps,
        zero_shot_every=0,
        progress=False,
        mpc={"icem": {"horizon": 5, "population": 20, "elites": 4, "iterations": 1}},
    )
    if small_ensemble:
        settings["config"] = {
            "model": {"ensemble": {"members": 3, "hidden": [32, 32], "epochs": 20}}
        }
    return settings
