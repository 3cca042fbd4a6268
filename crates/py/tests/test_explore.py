import threading
import time

import gymnasium as gym
import numpy as np
import pytest

import rfx
from quick import quick

QUICK = quick(small_ensemble=False)


def test_explore_returns_metrics_and_the_fitted_model(tmp_path):
    log = tmp_path / "run.mcap"
    r = rfx.explore(env="pendulum", strategy="opax", seed=1, log=log, **QUICK)
    assert r.env == "pendulum" and r.strategy == "opax" and r.seed == 1
    assert list(r.episode()) == [0, 1, 2]
    # The default preset trains on every transition (α is fitted on forecasts).
    assert list(r.train_size()) == [40, 80, 120]
    assert set(r.set_names()) == {"reference", "wide"}
    sigma = r.max_sigma("reference")
    assert sigma.shape == (3,) and np.all(sigma > 0)
    assert np.all(r.mean_sigma("reference") <= sigma)
    assert r.alpha().shape == (3, 3)
    assert r.log == log and log.exists()
    # The fitted model predicts Δs from (observation, action).
    pred = r.model.predict(np.zeros((4, 4)))
    assert pred.mean.shape == (4, 3)
    # The log agrees with the in-memory metrics.
    run = rfx.logs.load(log)
    np.testing.assert_array_equal(run.max_sigma("reference"), sigma)
    traj = run.arrays("/trajectory")
    assert traj["observation"].shape == (3 * 40, 3) and traj["action"].shape == (3 * 40, 1)
    assert list(np.unique(traj["episode"])) == [0, 1, 2]
    df = r.to_pandas()
    assert len(df) == 6 and set(df["set"]) == {"reference", "wide"}
    assert "seed 1: 3 episodes" in r.summary()
    # Where each episode's time went: the parts never exceed the whole.
    t = r.timings()
    parts = sum(t[k] for k in ("plan_seconds", "fit_seconds", "evaluation_seconds",
                               "zero_shot_seconds", "event_seconds"))
    assert np.all(t["seconds"] > 0) and np.all(parts <= t["seconds"])
    assert np.all(t["event_seconds"] > 0)  # the log's recording
    assert np.array_equal(df[df["set"] == "reference"]["episode_seconds"], t["seconds"])


def test_same_seed_same_result():
    a = rfx.explore(env="pendulum", strategy="orx", seed=4, **QUICK)
    b = rfx.explore(env="pendulum", strategy="orx", seed=4, **QUICK)
    np.testing.assert_array_equal(a.max_sigma(), b.max_sigma())
    q = np.random.default_rng(0).uniform(-1, 1, (10, 4))
    np.testing.assert_array_equal(a.model.predict(q).mean, b.model.predict(q).mean)


def test_zero_shot_returns_and_configured_envs():
    r = rfx.explore(
        env=rfx.envs.Pendulum(mass=1.2),
        strategy="random",
        **dict(QUICK, episodes=1, zero_shot_every=1, zero_shot_steps=20),
    )
    assert r.config["zero_shot_steps"] == 20
    assert r.task_names() == ["swing-up", "keep-down"]
    assert np.isfinite(r.returns("swing-up")).all()
    with pytest.raises(KeyError, match="balance"):
        r.returns("balance")


def test_safety_constraints_count_violations():
    limit = {"constraints": [{"coefficients": [0.0, 0.0, 1.0], "bound": 0.5},
                             {"coefficients": [0.0, 0.0, -1.0], "bound": 0.5}]}
    r = rfx.explore(env="pendulum", strategy="opax", mpc={**QUICK["mpc"], "safety": limit},
                    **{k: v for k, v in QUICK.items() if k != "mpc"})
    v = r.violations()
    assert v.shape == (3,) and v.dtype.kind == "i" and np.all(v >= 0)
    assert rfx.explore(env="pendulum", **QUICK).violations() is None
    with pytest.raises(rfx.ConfigError, match="safety"):
        rfx.explore(env="pendulum", mpc={"safety": {"beta": -1.0, "constraints": []}},
                    progress=False, episodes=1, steps=5)


def test_the_safety_filter_reports_its_interventions():
    # |θ̇| ≤ 0.5 on the pendulum: a limit random actions break and the filter must defend.
    limit = {"constraints": [{"coefficients": [0.0, 0.0, 1.0], "bound": 0.5},
                             {"coefficients": [0.0, 0.0, -1.0], "bound": 0.5}],
             "filter": {"horizon": 10}}
    r = rfx.explore(env="pendulum", strategy="opax", mpc={**QUICK["mpc"], "safety": limit},
                    **{k: v for k, v in QUICK.items() if k != "mpc"})
    n = r.interventions()
    assert n.shape == (3,) and n[0] == -1 and np.all(n[1:] >= 0) and n[1:].sum() > 0
    assert rfx.explore(env="pendulum", **QUICK).interventions() is None
    with pytest.raises(rfx.ConfigError, match="mpc.safety.filter.horizon"):
        rfx.explore(env="pendulum",
                    mpc={"safety": {"constraints": [], "filter": {"horizon": 0}}},
                    progress=False, episodes=1, steps=5)


def test_settings_errors_name_the_setting():
    with pytest.raises(rfx.ConfigError, match="horizn.*valid.*horizon"):
        rfx.explore(env="pendulum", mpc={"icem": {"horizn": 3}}, progress=False)
    with pytest.raises(rfx.ConfigError, match="opx.*opax"):
        rfx.explore(env="pendulum", strategy="opx", progress=False)
    with pytest.raises(rfx.ConfigError, match="unknown environment|valid"):
        rfx.explore(env="nope", progress=False)


def _keep_down_after_episode_0(log):
    steps = rfx.logs.load(log).messages("/trajectory")
    return sum(m["rewards"]["keep-down"] for m in steps if m["episode"] > 0)


def test_hucrl_explores_on_its_exploration_task(tmp_path):
    settings = dict(quick(), seed=2)
    r = rfx.explore(env="pendulum", strategy="hucrl", exploration_task="keep-down",
                    log=tmp_path / "hucrl.mcap", **settings)
    assert r.strategy == "hucrl" and r.config["exploration_task"] == "keep-down"
    assert list(r.episode()) == [0, 1, 2]
    random = rfx.explore(env="pendulum", strategy="random", log=tmp_path / "random.mcap",
                         **settings)
    assert random.config["exploration_task"] is None
    # Planning the keep-down reward keeps the pendulum nearer its hanging rest than random
    # torques do (episode 0 is random for both).
    assert _keep_down_after_episode_0(r.log) > _keep_down_after_episode_0(random.log)


def test_hucrl_settings_errors_name_the_setting():
    with pytest.raises(rfx.ConfigError, match="exploration_task.*zero-shot tasks"):
        rfx.explore(env="pendulum", strategy="hucrl", progress=False)
    with pytest.raises(rfx.ConfigError, match="exploration_task.*swing-up, keep-down"):
        rfx.explore(env="pendulum", strategy="hucrl", exploration_task="keep-up", **quick())
    with pytest.raises(rfx.ConfigError, match="exploration_task.*reward-free"):
        rfx.explore(env="pendulum", strategy="opax", exploration_task="keep-down",
                    progress=False)
    # A Gymnasium environment has no zero-shot tasks to explore on.
    with pytest.raises(rfx.ConfigError, match="exploration_task.*has none"):
        rfx.explore(env="Pendulum-v1", strategy="hucrl", exploration_task="keep-down",
                    **quick())


def test_compare_gives_the_exploration_task_to_hucrl_only():
    # The task in config= reaches hucrl; the reward-free strategy runs without it.
    settings = dict(quick(episodes=2, steps=10))
    settings["config"] = dict(settings["config"], exploration_task="keep-down")
    c = rfx.compare(env="pendulum", strategies=["random", "hucrl"], seeds=1, processes=1,
                    **settings)
    assert [(r.strategy, r.config["exploration_task"]) for r in c.results] == [
        ("random", None),
        ("hucrl", "keep-down"),
    ]


def test_gymnasium_pendulum_through_the_adapter(tmp_path):
    log = tmp_path / "gym.mcap"
    r = rfx.explore(env="Pendulum-v1", strategy="opax", log=log, **QUICK)
    assert r.env == "Pendulum-v1"
    assert r.set_names() == ["eval"] and np.all(r.max_sigma("eval") > 0)
    # Episodes of 40 steps, every transition trains (the foreign preset holds none out).
    assert list(r.train_size()) == [40, 80, 120]
    run = rfx.logs.load(log)
    assert len(run.messages("/trajectory")) == 3 * 40
    assert run.header["system"]["name"] == "Pendulum-v1"
    # Any Gymnasium environment object works too, here with its own continuous actions.
    car = rfx.explore(env=gym.make("MountainCarContinuous-v0"), strategy="orx", **QUICK)
    assert car.model.predict(np.zeros((1, 3))).mean.shape == (1, 2)


def test_a_gymnasium_environment_gets_the_foreign_preset():
    pendulum = rfx.explorer_config("pendulum")
    # Pendulum-v1 steps at 0.05 s for at most 200 steps: the default pendulum's look-ahead,
    # model and episode-saving choices (every transition trains, α fitted on forecasts).
    gym_pendulum = rfx.explorer_config("Pendulum-v1")
    assert gym_pendulum["mpc"] == pendulum["mpc"] and gym_pendulum["model"] == pendulum["model"]
    for key in ("holdout_every", "calibration_data", "forecast_episodes"):
        assert gym_pendulum[key] == pendulum[key]
    assert gym_pendulum["holdout_every"] == 0
    # Its tasks run whole episodes, after every 5th exploration episode and the last.
    assert gym_pendulum["zero_shot_every"] == 5 and pendulum["zero_shot_every"] == 1
    assert gym_pendulum["zero_shot_steps"] == 200
    # MountainCarContinuous-v0 has no dt: its render rate (30 fps) gives dt = 1/30 s, so
    # 0.75 s is 22.5 steps, rounded to 23; its step limit is 999.
    car = rfx.explorer_config(gym.make("MountainCarContinuous-v0"), steps=50)
    assert car["steps"] == 50 and car["mpc"]["icem"]["horizon"] == 23
    assert rfx.explorer_config("MountainCarContinuous-v0")["steps"] == 999
    with pytest.raises(rfx.ConfigError, match="horizn.*valid.*horizon"):
        rfx.explorer_config("Pendulum-v1", mpc={"icem": {"horizn": 3}})


def test_a_keyword_argument_or_a_file_names_the_preset(tmp_path):
    default, fast = rfx.explorer_config("pendulum"), rfx.explorer_config("pendulum", preset="fast")
    assert (default["mpc"]["reward"], fast["mpc"]["reward"]) == ("variance", "information-gain")
    assert (default["holdout_every"], fast["holdout_every"]) == (0, 5)
    assert default["mpc"]["icem"] == fast["mpc"]["icem"]
    path = tmp_path / "fast.toml"
    path.write_text('preset = "fast"\nseed = 3\n')
    from_file = rfx.explorer_config("pendulum", config=path)
    assert from_file == {**fast, "seed": 3}
    # A keyword argument comes after the file: it wins.
    assert rfx.explorer_config("pendulum", config=path, preset="default")["holdout_every"] == 0
    with pytest.raises(rfx.ConfigError, match="quick.*default.*fast"):
        rfx.explorer_config("pendulum", preset="quick")


def test_config_files_and_keyword_arguments_merge_in_order(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text("episodes = 4\nseed = 9\n[mpc.icem]\nhorizon = 7\n")
    c = rfx.explorer_config("cartpole", config=path, seed=2, mpc={"icem": {"elites": 3}})
    assert (c["episodes"], c["seed"]) == (4, 2)
    assert (c["mpc"]["icem"]["horizon"], c["mpc"]["icem"]["elites"]) == (7, 3)
    assert c["zero_shot_mpc"]["icem"]["horizon"] == 50  # the cart-pole preset's
    path.write_text("[mpc.icem]\nhorizn = 7\n")
    with pytest.raises(rfx.ConfigError, match="run.toml.*horizn"):
        rfx.explorer_config("cartpole", config=path)


class Exploding(gym.Env):
    """Raises its own exception on the 15th step."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(-10.0, 10.0, (2,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float64)
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = np.zeros(2)
        return self.s.copy(), {}

    def step(self, action):
        self.t += 1
        if self.t == 15:
            raise ZeroDivisionError("boom at step 15")
        self.s = np.clip(self.s + [0.1 * action[0], -0.05 * self.s[0]], -10, 10)
        return self.s.copy(), 0.0, False, False, {}


def test_python_exceptions_come_back_unchanged(tmp_path):
    log = tmp_path / "boom.mcap"
    with pytest.raises(ZeroDivisionError, match="boom at step 15"):
        rfx.explore(env=Exploding(), log=log, **QUICK)
    # The run log is finished, with the failure recorded.
    run = rfx.logs.load(log)
    assert run.messages("/run/end")[0]["status"] == "failed"
    assert len(run.messages("/trajectory")) == 14


def test_the_gil_is_released_during_a_run():
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    thread = threading.Thread(target=tick)
    thread.start()
    try:
        start = time.perf_counter()
        rfx.explore(env="pendulum", **dict(QUICK, episodes=2, steps=60))
        end = time.perf_counter()
    finally:
        stop.set()
        thread.join()
    during = [t for t in ticks if start < t < end]
    # A thread starved of the GIL would tick a handful of times; a free one ticks about
    # once a millisecond throughout the run.
    assert len(during) > 0.2 * (end - start) / 0.001, (len(during), end - start)


def test_ctrl_c_stops_between_steps_and_keeps_the_log(tmp_path, ctrl_c):
    log = tmp_path / "interrupted.mcap"
    with ctrl_c(), pytest.raises(KeyboardInterrupt):
        rfx.explore(env="pendulum", log=log, **dict(QUICK, episodes=200))
    run = rfx.logs.load(log)
    end = run.messages("/run/end")[0]
    assert end["status"] == "failed" and "interrupted" in end["error"]
    assert 0 < len(run.messages("/trajectory")) < 200 * 40


def test_compare_runs_strategies_and_seeds_in_processes():
    c = rfx.compare(env="pendulum", strategies=["orx", "random"], seeds=2, processes=2, **QUICK)
    assert [(r.strategy, r.seed) for r in c.results] == [
        ("orx", 0),
        ("orx", 1),
        ("random", 0),
        ("random", 1),
    ]
    alone = rfx.explore(env="pendulum", strategy="random", seed=1, **QUICK)
    np.testing.assert_array_equal(c.results[3].max_sigma(), alone.max_sigma())
    assert len(c.to_pandas()) == 4 * 3 * 2


def _failing_reward(obs, action):
    # Passes the check on two rows a run makes before it starts; fails when planned on.
    if len(obs) > 2:
        raise ZeroDivisionError("the exploration task's reward fails")
    return -np.abs(obs[:, 0])


@pytest.mark.parametrize("processes", [1, 2])
def test_compare_keeps_the_finished_runs_when_one_fails(processes):
    # H-UCRL plans the task's reward from its second episode, and its runs fail there;
    # random's never call it (no zero-shot solves), and finish.
    settings = quick(episodes=2, steps=20)
    failing = rfx.Task("fails", _failing_reward)
    with pytest.raises(rfx.TaskError, match="task .fails.*reward fails") as failed:
        rfx.compare(env="Pendulum-v1", strategies=["random", "hucrl"], seeds=2,
                    processes=processes, tasks=[failing], exploration_task="fails", **settings)
    kept = failed.value.comparison
    assert [(r.strategy, r.seed) for r in kept.results] == [("random", 0), ("random", 1)]
    alone = rfx.explore(env="Pendulum-v1", strategy="random", seed=1, tasks=[failing],
                        **settings)
    np.testing.assert_array_equal(kept.results[1].max_sigma("eval"), alone.max_sigma("eval"))


def test_compare_refuses_settings_no_run_can_use_before_any_run(tmp_path):
    # PETS samples the members of an ensemble; a GP has one. It was found only when PETS's
    # first run planned, after random's runs had been spent.
    with pytest.raises(rfx.ConfigError, match="strategy = pets.*'gp' has 1"):
        rfx.compare(env="pendulum", strategies=["random", "pets"], seeds=2, model="gp",
                    log_dir=tmp_path, **QUICK)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(rfx.ConfigError, match="strategy = pets.*'sparse-gp' has 1"):
        rfx.explorer_config("Reacher-v5", strategy="pets", model={"kind": "sparse-gp"})


class ExplodingLater(Exploding):
    """Raises on the 95th step: in the third episode of 40 steps, after two finished ones."""

    def step(self, action):
        self.t += 1
        if self.t == 95:
            raise ZeroDivisionError("boom at step 95")
        self.s = np.clip(self.s + [0.1 * action[0], -0.05 * self.s[0]], -10, 10)
        return self.s.copy(), 0.0, False, False, {}


def test_a_run_that_stops_hands_over_the_episodes_it_finished(tmp_path):
    with pytest.raises(ZeroDivisionError, match="boom at step 95") as stopped:
        rfx.explore(env=ExplodingLater(), log=tmp_path / "late.mcap", **QUICK)
    partial = stopped.value.result
    assert isinstance(partial, rfx.ExploreResult)
    assert [e["episode"] for e in partial.episodes] == [0, 1]
    # The model fitted after the last finished episode is there and predicts.
    mean, std = partial.model.predict(np.zeros((1, 3)))[:2]
    assert mean.shape == (1, 2) and np.all(np.isfinite(mean))
    assert not hasattr(stopped.value, "run")


def test_a_run_that_stops_before_finishing_an_episode_has_no_result(tmp_path):
    with pytest.raises(ZeroDivisionError) as stopped:
        rfx.explore(env=Exploding(), log=tmp_path / "early.mcap", **QUICK)
    partial = getattr(stopped.value, "result", None)
    assert partial is None or partial.episodes == []
