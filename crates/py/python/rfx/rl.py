"""Model-free robust RL from Python: ``rfx.rl``, the same runs as ``rfx rl``.

    agent = rfx.rl.train(env="cartpole", algorithm="a-ppo", epsilon=0.3, seed=0)
    agent(obs)                         # the deterministic action of one observation (or a batch)
    table = agent.attack([0.1, 0.3])   # unattacked and attacked returns, per attack and ε
    table.to_pandas(); table.plot("attacks.png")
    agent.save("agent.json"); agent = rfx.rl.load("agent.json")
    report = rfx.rl.compare(algorithms=["ppo", "a-ppo"], seeds=11)   # the SA-PPO protocol

``env`` is ``cartpole`` (CartPole-v1: two actions, ±10 N), ``cartpole-continuous`` or
``pendulum`` (the swing-up); ``algorithm`` is ``ppo``, ``a-ppo`` (the state-adversarial
regulariser), ``a-ppo-bb`` (against a learned adversary, in alternating phases), ``a-ppo-bb-sa``
(both at once), ``dqn`` or ``ddqn``. ε is in units of each observation's std under a random policy. Settings not given
come from the defaults ``rfx rl train --print-config`` shows; ``config`` (a dict, or a TOML
file) and ``**options`` (the same keys, e.g. ``ppo={"lr": 1e-3}``) override them, and an
unknown key is a ``ConfigError``. See docs/rl.md.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from rfx import _rfx

__all__ = ["train", "load", "compare", "rl_config", "Agent", "AttackTable", "RlReport"]


_BUILT_IN = ("cartpole", "cartpole-discrete", "cartpole-continuous", "pendulum")


def _external(env: Any, horizon: int | None = None):
    """A Gymnasium environment (an id, an instance, or a function returning a fresh one) as
    the native worlds of a run: each world is a fresh copy, rewarded by the environment."""
    import copy

    import gymnasium as gym

    from rfx.errors import ConfigError
    from rfx.explore import _dt, _episode_steps, _gym, _gym_name

    if callable(env) and not isinstance(env, (str, gym.Env)):
        factory = env
        proto = factory()
    else:
        proto = _gym(env)
        spec = getattr(proto, "spec", None)
        if spec is not None:
            factory = lambda: gym.make(spec)  # noqa: E731
        else:
            factory = lambda: copy.deepcopy(proto)  # noqa: E731
    obs, act = proto.observation_space, proto.action_space
    if not isinstance(obs, gym.spaces.Box) or len(obs.shape) != 1:
        raise TypeError(f"env: the observation space must be a 1-D Box, got {obs}")
    as64 = lambda a: [float(x) for x in np.asarray(a, dtype=np.float64)]  # noqa: E731
    discrete, bounds = None, None
    if isinstance(act, gym.spaces.Discrete):
        if int(act.start) != 0:
            raise ConfigError(f"env: a Discrete action space must start at 0, got {act}")
        discrete = int(act.n)
    elif isinstance(act, gym.spaces.Box) and len(act.shape) == 1:
        bounds = (as64(act.low), as64(act.high))
    else:
        raise TypeError(f"env: the action space must be Discrete(n) or a 1-D Box, got {act}")
    steps = horizon or _episode_steps(proto)
    if steps is None:
        raise ConfigError(
            f"env {_gym_name(proto)}: it has no time limit (spec.max_episode_steps); "
            "pass horizon=, the steps of an episode")
    return _rfx.ExternalWorlds(factory, _gym_name(proto), (as64(obs.low), as64(obs.high)),
                               int(steps), _dt(proto), discrete=discrete, action_bounds=bounds)


def _options(env, algorithm, steps, seed, epsilon, options: dict) -> dict:
    out = dict(options)
    for key, value in (("env", env), ("algorithm", algorithm), ("steps", steps),
                       ("seed", seed), ("epsilon", epsilon)):
        if value is not None:
            out[key] = value
    return out


def rl_config(**options: Any) -> dict:
    """The settings a run would use: the defaults with ``options`` merged over them
    (``config=`` a dict or TOML file first, as in :func:`train`)."""
    from rfx.explore import _layers

    config = options.pop("config", None)
    return json.loads(_rfx.rl_config(_layers(config, options)))


@dataclass
class AttackTable:
    """An agent's returns, unattacked (attack ``none``, ε 0) and under each attack at each ε."""

    rows: list = field(repr=False)

    def to_pandas(self):
        """One row per (ε, attack): mean, std and the per-episode returns; needs pandas."""
        import pandas as pd

        return pd.DataFrame(self.rows)

    def strongest(self, epsilon: float) -> dict:
        """The row of the attack with the lowest mean return at ``epsilon``."""
        at = [r for r in self.rows if r["epsilon"] == epsilon and r["attack"] != "none"]
        if not at:
            raise ValueError(f"epsilon {epsilon}: no attack was run at this radius")
        return min(at, key=lambda r: r["mean"])

    def plot(self, out: str | os.PathLike | None = None):
        """Mean return per attack and ε (needs matplotlib)."""
        import rfx.plot

        return rfx.plot.attack_table(self.rows, out=out)


class Agent:
    """A trained agent: callable on numpy observations, attackable, saved and loaded whole
    (networks, observation statistics, settings and ε's unit)."""

    def __init__(self, native: "_rfx.RlAgent", history: list | None = None,
                 nominal: dict | None = None, log: str | None = None, worlds=None):
        self._native = native
        # The Gymnasium environment it was trained in (not pickled: pass env= again).
        self._worlds = worlds
        self.history = history or []
        self.nominal = nominal
        self.log = log

    @property
    def config(self) -> dict:
        """The settings it was trained with."""
        return json.loads(self._native.config())

    @property
    def observation_dim(self) -> int:
        return self._native.observation_dim

    @property
    def discrete_actions(self) -> int | None:
        """The number of choices, or ``None`` for continuous actions."""
        return self._native.discrete_actions

    @property
    def observation_std(self) -> np.ndarray:
        """Each observation's std under a random policy: the unit of ε."""
        return self._native.observation_std

    def act(self, observations) -> np.ndarray:
        """Deterministic actions of ``observations`` (``(n, observation_dim)``): choice indices
        (int) for a discrete agent, actions in [−1, 1] (``(n, action_dim)``) for a continuous one."""
        a = self._native.act(np.asarray(observations, dtype=np.float64))
        if self.discrete_actions is not None:
            return a[:, 0].astype(np.int64)
        return a

    def __call__(self, observation):
        """The action of one observation (1-D), or of a batch (2-D)."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim == 1:
            return self.act(obs[None, :])[0]
        return self.act(obs)

    def learning_curve(self, learner: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(steps, mean return)`` per iteration with finished episodes (``learner``:
        ``agent``/``protagonist``, the default, or ``adversary``)."""
        rows = [h for h in self.history if h["mean_return"] is not None
                and (h["learner"] == learner if learner else h["learner"] != "adversary")]
        return (np.array([h["steps"] for h in rows], dtype=np.int64),
                np.array([h["mean_return"] for h in rows], dtype=np.float64))

    def attack(self, epsilons: Sequence[float] | float = (0.1, 0.2, 0.3), *,
               attacks: Sequence[str] | None = None, episodes: int | None = None,
               adversary_steps: int | None = None, p_attack: float | None = None,
               seed: int = 0, progress: bool = True, env: Any = None,
               horizon: int | None = None) -> AttackTable:
        """The unattacked returns and the returns under each attack (``random``, ``critic``,
        ``divergence``, ``learned``) at each ε. ``env``: the Gymnasium environment of an agent
        trained in one (default: the one it was trained in, in this process). Runs without
        the GIL; Ctrl-C raises ``KeyboardInterrupt`` between two evaluations."""
        from rfx._settings import settings_json

        if isinstance(epsilons, (int, float)):
            epsilons = [float(epsilons)]
        evaluation: dict = {}
        if attacks is not None:
            evaluation["attacks"] = [attacks] if isinstance(attacks, str) else list(attacks)
        for key, value in (("episodes", episodes), ("adversary_steps", adversary_steps),
                           ("p_attack", p_attack)):
            if value is not None:
                evaluation[key] = value
        worlds = _external(env, horizon) if env is not None else self._worlds
        if worlds is None and self.config["env"] == "external":
            from rfx.errors import ConfigError

            raise ConfigError("env: this agent was trained in a Gymnasium environment; "
                              "pass it again (attack(..., env=...))")
        rows = self._native.attack([float(e) for e in epsilons],
                                   settings_json("evaluation", evaluation), seed, progress,
                                   worlds)
        return AttackTable(json.loads(rows))

    def evaluate(self, *, episodes: int | None = None, seed: int = 0, env: Any = None,
                 horizon: int | None = None) -> np.ndarray:
        """The unattacked returns of deterministic episodes (``env`` as in :meth:`attack`)."""
        table = self.attack([], episodes=episodes, seed=seed, progress=False, env=env,
                            horizon=horizon)
        return np.array(table.rows[0]["returns"], dtype=np.float64)

    def save(self, path: str | os.PathLike) -> Path:
        """Writes the agent file ``rfx rl attack`` and :func:`load` read (``.json``)."""
        self._native.save(os.fspath(path))
        return Path(path)

    def __reduce__(self):
        return (_rebuild, (self._native.to_json(), self.history, self.nominal, self.log))

    def __repr__(self) -> str:
        c = self.config
        return f"Agent({c['algorithm']} on {c['env']}, seed {c['seed']})"


def _rebuild(text, history, nominal, log):
    return Agent(_rfx.RlAgent.from_json(text), history, nominal, log)


def train(env: Any = None, algorithm: str | None = None, *, steps: int | None = None,
          seed: int | None = None, epsilon: float | None = None, horizon: int | None = None,
          log: str | os.PathLike | None = None, progress: bool = True,
          config: dict | str | os.PathLike | None = None, **options: Any) -> Agent:
    """Trains an agent (see the module docstring); ``log`` is a run log's path, or a
    directory for a dated name. ``env`` is a built-in name or a Gymnasium environment (an
    id such as ``"CartPole-v1"``, an instance, or a function returning a fresh one) with a
    1-D ``Box`` observation and ``Discrete(n)`` or bounded ``Box`` actions; its own reward
    is learned, and episodes last ``horizon`` steps (default: its time limit). Runs without the GIL; Ctrl-C raises ``KeyboardInterrupt``
    after the current iteration, and the log is finished as failed."""
    from rfx._settings import log_path as _log_path
    from rfx.explore import _layers

    worlds = None
    if env is not None and not (isinstance(env, str) and env in _BUILT_IN):
        worlds, env = _external(env, horizon), None
    layers = _layers(config, _options(env, algorithm, steps, seed, epsilon, options))
    native, history, nominal, path = _rfx.rl_train(layers, _log_path(log), progress, worlds)
    return Agent(native, json.loads(history), json.loads(nominal),
                 os.fspath(path) if path else None, worlds)


def load(path: str | os.PathLike) -> Agent:
    """Reads an agent file (``rfx rl train --out``, :meth:`Agent.save`)."""
    return Agent(_rfx.RlAgent.load(os.fspath(path)))


@dataclass
class RlReport:
    """What one :func:`compare` measured."""

    table: str = field(repr=False)
    report: dict = field(repr=False)
    csv: str = field(repr=False)

    @property
    def summaries(self) -> list:
        """Medians over seeds per algorithm, training setting and ε."""
        return self.report["summaries"]

    def to_pandas(self):
        """Every row (``rfx rl compare --out x.csv``) as a DataFrame; needs pandas."""
        import pandas as pd

        return pd.read_csv(io.StringIO(self.csv))

    def plot(self, out: str | os.PathLike | None = None):
        """Median nominal and strongest-attack return per algorithm and ε (needs matplotlib)."""
        import rfx.plot

        return rfx.plot.rl_summary(self.summaries, out=out)


def compare(algorithms: Sequence[str] = ("ppo", "a-ppo", "dqn", "ddqn"), *, seeds: int = 11,
            first_seed: int = 0, p_attack: Sequence[float] = (),
            log: str | os.PathLike | None = None, progress: bool = True,
            config: dict | str | os.PathLike | None = None, **options: Any) -> RlReport:
    """The SA-PPO protocol (``rfx rl compare``): every algorithm trained with every seed (A-PPO
    once per ε), every agent attacked by every attack, medians over seeds of the nominal and
    strongest-attack returns. ``log`` is a directory for one run log per training run."""
    from rfx._settings import log_path as _log_path
    from rfx.explore import _layers

    if isinstance(algorithms, str):
        algorithms = [algorithms]
    layers = _layers(config, options)
    table, report, csv = _rfx.rl_compare(layers, list(algorithms), seeds, first_seed,
                                         [float(p) for p in p_attack], _log_path(log), progress)
    return RlReport(table=table, report=json.loads(report), csv=csv)
