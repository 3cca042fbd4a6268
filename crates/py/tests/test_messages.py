"""What rfx says about bad input from Python: each error
names the argument or setting, the value and what is valid; wrong types are TypeErrors."""

import gymnasium as gym
import numpy as np
import pytest

import rfx
from rfx.models import Ensemble, GaussianProcess

TINY = dict(episodes=1, steps=5, zero_shot_every=0, progress=False,
            mpc={"icem": {"horizon": 3, "population": 8, "elites": 2, "iterations": 1}},
            model="ensemble")


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -np.inf, np.float32("nan")])
def test_non_finite_settings_name_their_path(bad):
    # It was a JSON parse error "at line 1 column 40".
    with pytest.raises(rfx.ConfigError, match=r"`mpc\.icem\.initial_std` = (nan|inf|-inf): "
                                              r"expected a finite number"):
        rfx.explorer_config("pendulum", mpc={"icem": {"initial_std": bad}})
    with pytest.raises(rfx.ConfigError, match=r"`calibration\.levels\[1\]` = nan"):
        rfx.explorer_config("pendulum", config={"calibration": {"levels": [0.5, bad * 0 + np.nan]}})
    with pytest.raises(rfx.ConfigError, match=r"`params\.mass` = (nan|inf|-inf)"):
        rfx.envs.Pendulum(mass=bad)
    with pytest.raises(rfx.ConfigError, match=r"`learning_rate` = (nan|inf|-inf)"):
        Ensemble(learning_rate=bad)
    assert issubclass(rfx.ConfigError, ValueError)


def test_wrong_types_are_type_errors_naming_the_setting():
    cases = [
        (dict(episodes=True), r"`episodes` = true: expected an integer in 0\.\.="),
        (dict(episodes=2.5), r"`episodes` = 2\.5: expected an integer"),
        (dict(episodes="ten"), r"`episodes` = \"ten\": expected an integer"),
        (dict(mpc={"icem": {"horizon": [3]}}), r"`mpc\.icem\.horizon` = \[3\]"),
        (dict(mpc={"beta": "high"}), r"`mpc\.beta` = \"high\": expected a number"),
        (dict(mpc=3), r"`mpc` = 3: expected a table of settings"),
        (dict(strategy=5), r"`strategy` = 5: expected a name \(a string\)"),
        (dict(mpc={"icem": {"horizon": object()}}), r"`mpc\.icem\.horizon` = <object"),
        (dict(mpc={1: 2}), r"setting names are strings"),
    ]
    for kwargs, message in cases:
        with pytest.raises(TypeError, match=message):
            rfx.explorer_config("pendulum", **kwargs)
    with pytest.raises(TypeError, match="config: expected a dict of settings or the path"):
        rfx.explorer_config("pendulum", config=5)
    # A value of the right type out of range stays a ValueError (ConfigError).
    with pytest.raises(rfx.ConfigError, match=r"`episodes` = -3: expected an integer in 0\.\.="):
        rfx.explorer_config("pendulum", episodes=-3)
    # numpy scalars are numbers.
    assert rfx.explorer_config("pendulum", episodes=np.int64(4), seed=np.uint8(3))["episodes"] == 4
    with pytest.raises(TypeError, match=r"mass.*expected a number"):
        rfx.envs.Pendulum(mass="heavy")


def test_range_errors_state_the_range():
    with pytest.raises(rfx.ConfigError, match=r"mpc\.icem\.keep_elites = 2: expected a fraction "
                                              r"in \[0, 1\]"):
        rfx.explorer_config("pendulum", mpc={"icem": {"keep_elites": 2}})
    with pytest.raises(rfx.ConfigError, match=r"learning_rate · weight_decay = 20000 · 0\.0001"):
        rfx.explorer_config("pendulum", model={"ensemble": {"learning_rate": 2e4}})
    with pytest.raises(rfx.ConfigError, match=r"learning_rate · weight_decay"):
        Ensemble(learning_rate=2e4)
    # It held out every transition and failed with "training inputs: no data".
    with pytest.raises(rfx.ConfigError, match=r"holdout_every = 1: expected 0 .* or at least 2"):
        rfx.explore(env="pendulum", holdout_every=1, **TINY)


def test_unknown_and_misplaced_names():
    with pytest.raises(rfx.ConfigError, match=r"unknown setting mpc\.icem\.extra\.x|"
                                              r"unknown setting mpc\.icem\.extra"):
        rfx.explorer_config("pendulum", mpc={"icem": {"extra": {"x": 1}}})
    with pytest.raises(rfx.ConfigError, match="unknown environment 'pendlum'.*pendulum"):
        rfx.explore(env="pendlum", progress=False)
    with pytest.raises(TypeError, match="env: expected a built-in name"):
        rfx.explore(env=5, progress=False)
    with pytest.raises(rfx.ConfigError, match=r"strategies = \[\]: expected at least one"):
        rfx.compare(strategies=[], seeds=1)
    with pytest.raises(rfx.ConfigError, match="expected at least one seed"):
        rfx.compare(strategies=["random"], seeds=0)


def test_a_missing_config_file_is_named(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(FileNotFoundError, match="config file") as e:
        rfx.explorer_config("pendulum", config=missing)
    assert e.value.filename == str(missing)
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        rfx.explore(env="pendulum", config=str(missing), progress=False)
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        rfx.robust_config(config=missing)


@pytest.mark.parametrize("log", [5, 2.5, True, b"x", ["run.mcap"]])
def test_log_must_be_a_path(tmp_path, monkeypatch, log):
    # `log=5` wrote a file named `5`.
    monkeypatch.chdir(tmp_path)
    with pytest.raises(TypeError, match=r"log: expected a path \(str or os\.PathLike\), or "
                                        r"None/False"):
        rfx.explore(env="pendulum", log=log, **TINY)
    with pytest.raises(TypeError, match="log: expected a path"):
        rfx.compare(strategies=["random"], seeds=1, log=log, **TINY)
    with pytest.raises(TypeError, match="log_dir: expected a path"):
        rfx.compare(strategies=["random"], seeds=1, log_dir=log, **TINY)
    with pytest.raises(TypeError, match="log: expected a path"):
        rfx.robust("model", methods=["ars"], seeds=1, log=log, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_log_false_writes_no_log(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert rfx.explore(env="pendulum", log=False, **TINY).log is None
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("bad", [
    np.zeros((20, 4), dtype=complex), np.zeros((20, 4), dtype=bool),
    np.zeros((20, 4), dtype="datetime64[s]"),
])
def test_arrays_of_other_types_are_refused_not_cast(bad):
    # A complex array lost its imaginary part silently.
    x = np.random.default_rng(0).normal(size=(20, 4))
    y = x[:, :3] * 0.5
    gp = GaussianProcess()
    dtype = str(bad.dtype)
    with pytest.raises(TypeError, match=rf"X: expected a real numeric array .*dtype.*"):
        gp.fit(bad, y)
    with pytest.raises(TypeError, match=r"Y: expected a real numeric array"):
        gp.fit(x, bad[:, :3])
    gp.fit(x, y)
    with pytest.raises(TypeError, match=r"X: expected a real numeric array"):
        gp.predict(bad)
    env = rfx.envs.Pendulum()
    env.reset(seed=0)
    with pytest.raises(TypeError, match=r"action: expected a real numeric array"):
        env.step(np.ones(1, dtype=bad.dtype))
    with pytest.raises(TypeError, match=r"eval_inputs: expected a real numeric array"):
        rfx.explore(env="Pendulum-v1", eval_inputs=bad, **TINY)
    assert dtype in str(pytest.raises(TypeError, gp.predict, bad).value)
    # Integers are numbers.
    gp.predict(np.zeros((2, 4), dtype=np.int32))


class OldGym(gym.Env):
    """The old Gym API: `step` returns (obs, reward, done, info)."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (2,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float64)

    def __init__(self, old_reset=False):
        self.old_reset = old_reset

    def reset(self, *, seed=None, options=None):
        self.s = np.zeros(2)
        return self.s.copy() if self.old_reset else (self.s.copy(), {})

    def step(self, action):
        self.s = np.clip(self.s + [0.1 * action[0], -0.05 * self.s[0]], -10, 10)
        return self.s.copy(), 0.0, False, {"TimeLimit.truncated": False}


def test_an_old_gym_step_is_a_type_error_explaining_the_api():
    # Read as Gymnasium's 5-tuple, `info` was `truncated`: every episode lasted one step.
    with pytest.raises(TypeError, match=r"step\(action\) returned a 4-tuple; a Gymnasium "
                                        r"environment returns \(observation, reward, terminated, "
                                        r"truncated, info\).*GymV21Environment-v0"):
        rfx.explore(env=OldGym(), **TINY)
    with pytest.raises(TypeError, match=r"reset\(seed=...\) returned a ndarray; .*"
                                        r"\(observation, info\)"):
        rfx.explore(env=OldGym(old_reset=True), **TINY)


def test_the_cart_pole_docstring_names_a_real_setting():
    # `mass_pole` is not a setting; the error lists the parameters, which include pole_mass.
    with pytest.raises(rfx.ConfigError, match="unknown setting mass_pole; valid: the "
                                              "parameters .*pole_mass.* and the settings .*start"):
        rfx.envs.CartPole(mass_pole=0.2)
    assert "pole_mass=0.2" in rfx.envs.__doc__ and "mass_pole" not in rfx.envs.__doc__
    env = rfx.envs.CartPole(task="balance", start="Upright", pole_mass=0.2)
    assert env.config["params"]["pole_mass"] == 0.2
