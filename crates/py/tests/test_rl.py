"""``rfx.rl``: ``rfx rl`` from Python on settings small enough to run in seconds. The agent
acts on numpy observations, survives saving and pickling bit for bit, is attacked, plots,
and bad settings are ``ConfigError``s."""

import pickle

import numpy as np
import pytest

import rfx
import rfx.rl

SMOKE = {"evaluation": {"episodes": 2, "epsilons": [0.3], "adversary_steps": 2048,
                        "std_episodes": 5}}


@pytest.fixture(scope="module")
def agent():
    return rfx.rl.train("cartpole", "ppo", steps=2048, seed=1, config=SMOKE, progress=False)


def test_a_trained_agent_acts_on_one_observation_or_a_batch(agent):
    assert agent.discrete_actions == 2 and agent.observation_dim == 5
    one = agent(np.zeros(5))
    assert isinstance(one, (int, np.integer)) and one in (0, 1)
    batch = agent(np.zeros((4, 5)))
    assert batch.shape == (4,) and batch.dtype == np.int64
    with pytest.raises(ValueError, match=r"\(n, 5\)"):
        agent(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        agent(np.full(5, np.nan))
    assert len(agent.observation_std) == 5
    steps, returns = agent.learning_curve()
    assert steps.tolist() == [2048] and returns.shape == (1,)
    assert agent.nominal["attack"] == "none" and len(agent.nominal["returns"]) == 2


def test_saving_and_pickling_keep_the_agent_bit_for_bit(agent, tmp_path):
    obs = np.random.default_rng(0).normal(scale=0.05, size=(16, 5))
    path = agent.save(tmp_path / "agent.json")
    loaded = rfx.rl.load(path)
    assert np.array_equal(loaded.act(obs), agent.act(obs))
    assert loaded.config == agent.config
    again = pickle.loads(pickle.dumps(agent))
    assert np.array_equal(again.act(obs), agent.act(obs))
    assert again.history == agent.history
    assert np.array_equal(loaded.evaluate(), agent.evaluate())


def test_the_attack_table_has_the_unattacked_row_and_each_attack(agent, tmp_path):
    table = agent.attack(0.3, attacks=["random", "divergence"], progress=False)
    kinds = [r["attack"] for r in table.rows]
    assert kinds == ["none", "random", "divergence"]
    assert table.strongest(0.3)["mean"] == min(r["mean"] for r in table.rows[1:])
    df = table.to_pandas()
    assert list(df["attack"]) == kinds
    out = tmp_path / "attacks.png"
    table.plot(out)
    assert out.stat().st_size > 0
    with pytest.raises(ValueError, match="no attack"):
        table.strongest(0.1)


def test_a_continuous_agent_returns_actions_in_the_box():
    agent = rfx.rl.train("pendulum", "ppo", steps=2048, seed=0, config=SMOKE, progress=False)
    assert agent.discrete_actions is None
    a = agent(np.array([1.0, 0.0, 0.0]))
    assert a.shape == (1,) and -1.0 <= a[0] <= 1.0


def test_bad_settings_are_config_errors_naming_the_setting():
    with pytest.raises(rfx.ConfigError, match="epsilon"):
        rfx.rl.train(epsilon=-1.0, progress=False)
    with pytest.raises(rfx.ConfigError, match="discrete"):
        rfx.rl.train("pendulum", "dqn", progress=False)
    with pytest.raises(rfx.ConfigError, match="learning_rate"):
        rfx.rl.train(ppo={"learning_rate": 0.1}, progress=False)
    assert rfx.rl.rl_config(algorithm="a-ppo")["a_ppo"]["steps"] == 10


def test_a_small_comparison_reports_medians_and_plots(tmp_path):
    config = {"evaluation": {**SMOKE["evaluation"], "attacks": ["random"]}}
    report = rfx.rl.compare(["ppo"], seeds=2, steps=2048, config=config, progress=False)
    assert "ppo" in report.table
    (summary,) = report.summaries
    assert summary["seeds"] == 2 and summary["epsilon"] == 0.3
    assert len(report.to_pandas()) == 2 * 2
    out = tmp_path / "summary.png"
    report.plot(out)
    assert out.stat().st_size > 0
