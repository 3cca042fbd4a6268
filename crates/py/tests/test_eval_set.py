"""The default evaluation set of a Gymnasium run: states a separate instance of the environment
visited under seeded random actions, with their observed Δobs as the truth; uniform points of
the boxes, with a warning, only when no separate instance can be made."""

import importlib

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control.pendulum import PendulumEnv

import rfx
from quick import quick

explore_module = importlib.import_module("rfx.explore")

QUICK = quick(episodes=2, steps=30)


class Captured(Exception):
    """Raised by the stand-in engine once ``explore`` has prepared its call."""


def _rng_states(env):
    return (env.unwrapped.np_random.bit_generator.state,
            env.action_space.np_random.bit_generator.state,
            env.observation_space.np_random.bit_generator.state)


def _prepared(monkeypatch, env, **kwargs):
    """What ``rfx.explore`` hands the engine for ``env``: ``(eval_inputs, eval_targets)`` and
    the random states and physical state of ``env`` at that moment. No run happens."""
    seen = {}

    def engine(gym_env, name, obs_bounds, act_bounds, dt, layers, eval_inputs, eval_targets,
               *rest):
        seen["inputs"], seen["targets"] = eval_inputs, eval_targets
        seen["rng"] = _rng_states(gym_env)
        # A Pendulum never reset has no state yet.
        seen["state"] = np.array(getattr(gym_env.unwrapped, "state", None), copy=True)
        raise Captured

    monkeypatch.setattr(explore_module._rfx, "explore_python", engine)
    with pytest.raises(Captured):
        rfx.explore(env=env, progress=False, **kwargs)
    return seen


def _pendulum(seed=5):
    env = gym.make("Pendulum-v1")
    env.reset(seed=seed)
    env.action_space.seed(seed + 1)
    env.observation_space.seed(seed + 2)
    return env


def test_the_default_set_of_pendulum_is_states_it_can_be_in_with_their_true_steps(monkeypatch):
    seen = _prepared(monkeypatch, _pendulum(), seed=3)
    x, y = seen["inputs"], seen["targets"]
    assert x.shape == (explore_module.EVAL_POINTS, 4) and y.shape == (explore_module.EVAL_POINTS, 3)
    # Visited states lie on the circle (float32 observations), uniform box points do not.
    np.testing.assert_allclose(x[:, 0] ** 2 + x[:, 1] ** 2, 1.0, atol=1e-5)
    box = explore_module._uniform_inputs(*explore_module._box_bounds(_pendulum()), 3)
    assert np.mean(np.abs(box[:, 0] ** 2 + box[:, 1] ** 2 - 1.0) > 1e-2) > 0.9
    assert np.all(np.abs(x[:, 3]) <= 2.0) and np.unique(x[:, 3]).size > 1000
    # Each target is one true step from its input: no reset counted as a step.
    truth = gym.make("Pendulum-v1").unwrapped
    truth.reset(seed=0)
    for i in range(0, len(x), 97):
        truth.state = np.array([np.arctan2(x[i, 1], x[i, 0]), x[i, 2]])
        obs, *_ = truth.step(x[i, 3:].astype(np.float32))
        np.testing.assert_allclose(obs - x[i, :3], y[i], atol=1e-4)


def test_building_the_default_set_leaves_the_callers_environment_alone(monkeypatch):
    env = _pendulum()
    before, state = _rng_states(env), np.array(env.unwrapped.state, copy=True)
    seen = _prepared(monkeypatch, env, seed=3)
    assert seen["rng"] == before
    np.testing.assert_array_equal(seen["state"], state)


def test_the_default_set_comes_from_the_runs_seed(monkeypatch):
    a = _prepared(monkeypatch, _pendulum(seed=1), seed=3)
    # Another state of the caller's environment does not change it; another seed does.
    b = _prepared(monkeypatch, _pendulum(seed=9), seed=3)
    c = _prepared(monkeypatch, _pendulum(seed=1), seed=4)
    np.testing.assert_array_equal(a["inputs"], b["inputs"])
    np.testing.assert_array_equal(a["targets"], b["targets"])
    assert not np.array_equal(a["inputs"], c["inputs"])
    # The seed of a config dict counts as the argument does.
    d = _prepared(monkeypatch, _pendulum(seed=1), config={"seed": 3})
    np.testing.assert_array_equal(a["inputs"], d["inputs"])


def test_a_run_on_the_default_set_measures_the_model_against_its_truth(monkeypatch):
    r = rfx.explore(env="Pendulum-v1", seed=2, **QUICK)
    assert r.set_names() == ["eval"] and r.error_set_names() == ["eval"]
    error, coverage = r.model_error("eval"), r.coverage("eval")
    assert error.shape == coverage.shape == (2,)
    assert np.all(np.isfinite(error)) and np.all(error > 0)
    assert np.all((0 <= coverage) & (coverage <= 1))
    # The run is the run on that set given explicitly.
    seen = _prepared(monkeypatch, gym.make("Pendulum-v1"), seed=2)
    monkeypatch.undo()
    given = rfx.explore(env="Pendulum-v1", seed=2, eval_inputs=seen["inputs"],
                        eval_targets=seen["targets"], **QUICK)
    np.testing.assert_array_equal(given.max_sigma("eval"), r.max_sigma("eval"))
    np.testing.assert_array_equal(given.model_error("eval"), error)


def test_without_a_spec_it_falls_back_to_the_box_and_says_so(monkeypatch):
    env = PendulumEnv()  # made directly: no spec to make a separate instance from
    assert env.spec is None
    with pytest.warns(UserWarning, match=r"no spec.*cos² \+ sin² ≠ 1.*Pass eval_inputs"):
        seen = _prepared(monkeypatch, env, seed=3)
    assert seen["targets"] is None
    np.testing.assert_array_equal(
        seen["inputs"],
        explore_module._uniform_inputs(*explore_module._box_bounds(env), 3),
    )


def test_given_points_are_used_as_given(monkeypatch):
    x = np.zeros((10, 4))
    seen = _prepared(monkeypatch, _pendulum(), eval_inputs=x)
    assert seen["inputs"] is x and seen["targets"] is None


def test_the_default_set_mixes_behaviours():
    x, _ = explore_module._visited_transitions(gym.make("Pendulum-v1"), 3, np.array([-2.0]),
                                               np.array([2.0]), 200)
    actions = x[:, 3]
    assert len(x) == explore_module.EVAL_POINTS
    # A third at the bounds (bang-bang) and the rest spread over the box.
    at_bounds = np.mean(np.abs(actions) == 2.0)
    assert 0.3 <= at_bounds <= 0.4
    inside = actions[np.abs(actions) < 2.0]
    assert np.unique(inside).size > 1000
    # Random walks move by small steps: somewhere in the set consecutive actions are close.
    steps = np.abs(np.diff(actions))
    assert np.mean(steps < 0.5) > 0.25


def test_cross_evaluation_measures_each_model_on_the_other_strategies_data():
    c = rfx.compare(env="Pendulum-v1", strategies=["opax", "random"], seeds=[0, 1],
                    processes=1, **QUICK)
    for r in c.results:
        x, y = r.data
        # The training transitions: all 2 × 30 (the foreign preset holds none out).
        assert x.shape == (60, 4) and y.shape == (60, 3)
        # Each target is the next step's observation minus this one's (steps 0 to 3 are
        # rows 0 to 3).
        np.testing.assert_allclose(x[1:4, :3] - x[:3, :3], y[:3], atol=1e-6)
    df = c.cross_evaluation()
    assert sorted(set(df["on"])) == ["opax", "pooled", "random"]
    # Each run has 60, fewer than the 1000 drawn: every one is in the pools.
    opax = c.by_strategy()["opax"][0]
    randoms = c.by_strategy()["random"]
    x = np.concatenate([r.data[0] for r in randoms])
    y = np.concatenate([r.data[1] for r in randoms])
    expected = np.abs(opax.model.predict(x).mean - y).sum(axis=1).mean()
    row = df[(df.strategy == "opax") & (df.seed == opax.seed) & (df.on == "random")]
    assert int(row.points.iloc[0]) == 120
    np.testing.assert_allclose(row.mean_error.iloc[0], expected, rtol=1e-12)
    # With two strategies the pool of the others is the one other strategy.
    pooled = df[(df.strategy == "opax") & (df.seed == opax.seed) & (df.on == "pooled")]
    np.testing.assert_allclose(pooled.mean_error.iloc[0], expected, rtol=1e-12)
    # Drawn subsets: 20 per run.
    small = c.cross_evaluation(points_per_run=20)
    assert set(small.points) == {40}
    with pytest.raises(rfx.ConfigError, match="points_per_run = 0"):
        c.cross_evaluation(points_per_run=0)
    with pytest.raises(rfx.ConfigError, match="at least two"):
        rfx.Comparison(c.by_strategy()["opax"]).cross_evaluation()
