"""The built-in two-link arm from Python: registered with Gymnasium, stepping with its two
torques and eight observations, its settings as keyword arguments, and one tiny exploration
run with its own evaluation sets and zero-shot tasks."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rfx
from quick import quick


def test_the_arm_is_registered_and_steps():
    assert "arm" in rfx.environments()
    env = gym.make("rfx/Arm-v0")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (8,) and env.action_space.shape == (2,)
    # Stretched along +x at rest: the fingertip at l1 + l2 = 0.21 m.
    np.testing.assert_allclose(obs, [1, 0, 1, 0, 0, 0, 0.21, 0], atol=1e-12)
    steps, truncated = 0, False
    while not truncated:
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated and np.isfinite(reward) and reward <= 0
        steps += 1
    assert steps == 200
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(rfx.envs.Arm())


def test_the_arm_takes_its_settings_and_tasks():
    env = rfx.envs.Arm(task="hold", start="Random", lengths=[0.2, 0.1])
    assert env.config["params"]["lengths"] == [0.2, 0.1]
    obs, _ = env.reset(seed=3)
    # The fingertip is the configured lengths'.
    q1, q2 = np.arctan2(obs[1], obs[0]), np.arctan2(obs[3], obs[2])
    tip = [0.2 * np.cos(q1) + 0.1 * np.cos(q1 + q2), 0.2 * np.sin(q1) + 0.1 * np.sin(q1 + q2)]
    np.testing.assert_allclose(obs[6:], tip, atol=1e-12)
    _, reward, _, _, _ = env.step(np.zeros(2))
    assert reward < 0
    with pytest.raises(rfx.ConfigError, match="valid choices: reach, hold"):
        rfx.envs.Arm(task="swing-up")
    with pytest.raises(rfx.ConfigError, match=r"lengths\[1\]"):
        rfx.envs.Arm(lengths=[0.1, -0.1])
    with pytest.raises(ValueError, match=r"expected shape \(2,\)"):
        env.step(np.zeros(1))


def test_the_arm_explores_for_a_tiny_episode():
    settings = quick(episodes=1, steps=20)
    # The arm's own zero-shot tasks too, with the exploration's small planner and 10 steps.
    settings.update(zero_shot_every=1, zero_shot_steps=10, zero_shot_mpc=settings["mpc"])
    result = rfx.explore(env="arm", strategy="opax", seed=0, **settings)
    assert result.env == "arm"
    assert result.set_names() == ["reference", "wide"]
    assert np.all(np.isfinite(result.max_sigma("wide")))
    assert np.all(np.isfinite(result.model_error("reference")))
    assert result.task_names() == ["reach", "hold"]
    reach = result.returns("reach")
    # −distance per step: at most 0.36 m from the target in a 0.21 m workspace.
    assert np.all((reach < 0) & (reach > -10 * 0.4)), reach
    mean, epistemic, _ = result.model.predict(np.zeros((4, 10)))
    assert mean.shape == (4, 8) and epistemic.shape == (4, 8)
