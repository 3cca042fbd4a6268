"""``rfx.rl`` on Gymnasium environments: the environment's own reward and time limit, Discrete
and Box actions (mapped from [−1, 1] onto the Box), attacks in the same environment, the
same agent for the same seed, and environments it cannot learn in refused by what is wrong."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

import rfx.rl
from rfx.errors import ConfigError

FAST = {"ppo": {"envs": 2, "steps_per_env": 64, "minibatch": 32, "epochs": 2},
        "evaluation": {"episodes": 2, "std_episodes": 3, "adversary_steps": 128}}


class Counter(gym.Env):
    """Reward 2 per step, terminated after 7 steps: a return of exactly 14. Records actions."""

    def __init__(self, discrete: bool = True):
        self.observation_space = gym.spaces.Box(-10.0, 10.0, shape=(2,), dtype=np.float64)
        self.action_space = (gym.spaces.Discrete(3) if discrete
                             else gym.spaces.Box(np.array([2.0]), np.array([4.0]), dtype=np.float64))
        self.actions = []
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0, float(self.np_random.uniform(-0.1, 0.1))]), {}

    def step(self, action):
        self.actions.append(action)
        self.t += 1
        return np.array([self.t / 10.0, 0.0]), 2.0, self.t >= 7, False, {}


def test_the_environment_s_own_reward_and_termination_are_learned_from():
    envs = []

    def make():
        envs.append(Counter())
        return envs[-1]

    agent = rfx.rl.train(make, "ppo", steps=128, horizon=50, config=FAST, progress=False)
    assert agent.config["env"] == "external" and agent.discrete_actions == 3
    assert agent.nominal["returns"] == [14.0, 14.0]
    # Discrete actions reach the environment as Python ints in range.
    acted = [a for e in envs for a in e.actions]
    assert acted and all(type(a) is int and 0 <= a < 3 for a in acted)


def test_box_actions_are_mapped_onto_the_box():
    envs = []

    def make():
        envs.append(Counter(discrete=False))
        return envs[-1]

    agent = rfx.rl.train(make, "ppo", steps=128, horizon=50, config=FAST, progress=False)
    assert agent.discrete_actions is None
    acted = np.concatenate([np.ravel(a) for e in envs for a in e.actions])
    assert acted.min() >= 2.0 and acted.max() <= 4.0 and acted.max() > acted.min()


def test_cartpole_v1_trains_repeats_and_is_attacked_in_its_environment():
    a = rfx.rl.train("CartPole-v1", "ppo", steps=256, seed=3, config=FAST, progress=False)
    b = rfx.rl.train("CartPole-v1", "ppo", steps=256, seed=3, config=FAST, progress=False)
    assert a._native.to_json() == b._native.to_json()
    obs = np.random.default_rng(0).normal(scale=0.05, size=(8, 4))
    assert a(obs).tolist() == b(obs).tolist()
    table = a.attack([0.3], attacks=["random", "learned"], seed=3, progress=False)
    assert [r["attack"] for r in table.rows] == ["none", "random", "learned"]
    assert table.rows[0]["mean"] == a.nominal["mean"]
    # A pickled agent keeps its networks, not the environment: attacks need it again.
    back = pickle.loads(pickle.dumps(a))
    with pytest.raises(ConfigError, match="Gymnasium environment"):
        back.evaluate()
    assert back.evaluate(env="CartPole-v1", seed=3).tolist() == a.nominal["returns"]


def test_environments_it_cannot_learn_in_are_refused_by_what_is_wrong():
    class NoLimit(Counter):
        pass

    with pytest.raises(ConfigError, match="time limit"):
        rfx.rl.train(NoLimit, "ppo", steps=128, config=FAST, progress=False)
    with pytest.raises(ConfigError, match="discrete"):
        rfx.rl.train("Pendulum-v1", "dqn", steps=128, config=FAST, progress=False)

    class Words(Counter):
        def __init__(self):
            super().__init__()
            self.observation_space = gym.spaces.Discrete(4)

    with pytest.raises(TypeError, match="1-D Box"):
        rfx.rl.train(Words, "ppo", steps=128, horizon=10, config=FAST, progress=False)

    class Raises(Counter):
        def step(self, action):
            raise RuntimeError("the robot's arm is stuck")

    with pytest.raises(RuntimeError, match="arm is stuck"):
        rfx.rl.train(Raises, "ppo", steps=128, horizon=10, config=FAST, progress=False)
    with pytest.raises(ConfigError, match="noise"):
        rfx.rl.train("CartPole-v1", "ppo", steps=128, noise=0.5, config=FAST, progress=False)
