"""One of Gymnasium's MuJoCo systems explored end to end, at CI size: a broken integration
(the environment, its spaces, the default evaluation set from a separate instance, the
planner on a 10-observation system) fails here."""

import gymnasium as gym
import numpy as np

import rfx
from quick import quick

# Not skipped when missing: requirements-test.txt installs it, and a missing MuJoCo is a
# broken integration.
import mujoco  # noqa: F401


def test_reacher_explores_two_short_episodes_and_measures_its_model():
    env = gym.make("Reacher-v5")
    # The shipped task, solved after episode 0 and the last, for 20 steps.
    settings = dict(quick(episodes=2, steps=50), zero_shot_every=2, zero_shot_steps=20)
    r = rfx.explore(env=env, strategy="opax", seed=3, **settings)
    assert [e["episode"] for e in r.episodes] == [0, 1]
    assert r.episodes[-1]["train_size"] > 0
    # σ and the true error on the default set (visited states of a separate instance).
    sigma = r.max_sigma("eval")
    error = r.model_error("eval")
    assert sigma.shape == (2,) and np.all(np.isfinite(sigma)) and np.all(sigma > 0)
    assert error.shape == (2,) and np.all(np.isfinite(error))
    # The model maps (10 observations, 2 actions) to 10 state changes.
    mean, epistemic, aleatoric = r.model.predict(np.zeros((3, 12)))
    assert mean.shape == epistemic.shape == (3, 10)
    assert np.all(np.isfinite(mean))
    # The target's position (outputs 4 and 5) never moves: predicted exactly, with no spread.
    np.testing.assert_array_equal(mean[:, 4:6], 0.0)
    np.testing.assert_array_equal(epistemic[:, 4:6], 0.0)
    assert np.all(np.delete(epistemic, [4, 5], axis=1) > 0)
    # The shipped task was solved on the model and scored by the environment's reward,
    # which is below 0 (a distance and a control cost).
    assert r.task_names() == ["reach"]
    reach = r.returns("reach")
    assert np.all(np.isfinite(reach)) and np.all(reach < 0)
