import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rfx


@pytest.mark.parametrize("cls", [rfx.envs.Pendulum, rfx.envs.CartPole])
def test_check_env_passes(cls):
    with warnings.catch_warnings():
        # The cart-pole's velocities are unbounded (an infinite Box), which the checker
        # warns about; everything it asserts must hold.
        warnings.simplefilter("ignore")
        check_env(cls())


@pytest.mark.parametrize("env_id", ["rfx/Pendulum-v0", "rfx/CartPole-v0"])
def test_registered_ids_make_time_limited_envs(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    steps = 0
    truncated = terminated = False
    while not (truncated or terminated):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
    assert steps <= 200
    assert truncated or terminated


def rollout(env, seed, n=50):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, reward, terminated, _, _ = env.step(env.action_space.sample())
        out.append(np.append(obs, reward))
        if terminated:
            break
    return out


def test_seeded_resets_are_reproducible():
    for make in (lambda: rfx.envs.Pendulum(start="Random"), rfx.envs.CartPole):
        a, b = rollout(make(), 3), rollout(make(), 3)
        assert all(np.array_equal(x, y) for x, y in zip(a, b))
        env = make()
        first = rollout(env, 3)
        rollout(env, 4)
        assert all(np.array_equal(x, y) for x, y in zip(first, rollout(env, 3)))
    r1, r2 = rollout(rfx.envs.Pendulum(start="Random"), 1), rollout(rfx.envs.Pendulum(start="Random"), 2)
    assert not np.array_equal(r1[0], r2[0])


def test_settings_are_keyword_arguments():
    light = rfx.envs.Pendulum(mass=0.5)
    heavy = rfx.envs.Pendulum(mass=2.0)
    assert light.config["params"]["mass"] == 0.5
    a, b = rollout(light, 0, 20), rollout(heavy, 0, 20)
    assert not np.allclose(a[-1], b[-1])
    noisy = rfx.envs.Pendulum(noise={"std": [0.1, 0.1, 0.5], "scale": 1.0})
    clean = rfx.envs.Pendulum()
    assert not np.array_equal(noisy.reset(seed=0)[0], clean.reset(seed=0)[0])
    with pytest.raises(rfx.ConfigError, match="masss.*valid"):
        rfx.envs.Pendulum(masss=2.0)
    with pytest.raises(rfx.ConfigError, match="mass"):
        rfx.envs.Pendulum(mass=-1.0)
    with pytest.raises(rfx.ConfigError, match="valid choices: swing-up, keep-down"):
        rfx.envs.Pendulum(task="balance")


def test_reward_is_the_task_reward():
    env = rfx.envs.Pendulum(task="swing-up")
    obs, _ = env.reset(seed=0)
    _, reward, _, _, _ = env.step(np.array([0.0]))
    # Hanging still at θ = π: the swing-up cost is θ² = π².
    assert reward == pytest.approx(-np.pi**2, rel=1e-6)


def test_render_draws_the_bodies():
    env = rfx.envs.Pendulum(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    painted = np.argwhere(frame.min(axis=2) < 250)
    # Hanging down: the rod is drawn below the centre, in a narrow vertical strip.
    assert painted[:, 0].min() >= 195 and painted[:, 0].max() > 300
    assert painted[:, 1].max() - painted[:, 1].min() < 20


def test_bad_actions_are_rejected():
    env = rfx.envs.Pendulum()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected shape \(1,\)"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan]))
    with pytest.raises(TypeError, match="numeric"):
        env.step(["left"])
