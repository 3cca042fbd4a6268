"""Type stubs of the native module; the public API is the pure-Python package around it."""

from os import PathLike
from typing import Any

import numpy as np

__version__: str

def environments() -> list[str]:
    """Names of the built-in environments."""

def task_strategies() -> list[str]:
    """Names of the strategies that plan a task's reward (``exploration_task``)."""

Layers = list[tuple[str, str, str]]
"""Settings layers, in order: `(source, format, text)`, format `json` (text: a JSON object)
or `toml-file` (text: a path)."""

def explorer_config(
    env: str | None = "pendulum", layers: Layers = [], dt: float = 1.0,
    episode_steps: int | None = None,
) -> str:
    """The explorer settings (JSON): the preset of `env` (None: a foreign system with time step
    `dt`) with `layers` merged over it."""

class Env:
    kind: str
    observation_dim: int
    action_dim: int
    dt: float
    def __init__(self, kind: str, config: str = "{}") -> None: ...
    def config_json(self) -> str: ...
    def observation_bounds(self) -> tuple[list[float], list[float]]: ...
    def action_bounds(self) -> tuple[list[float], list[float]]: ...
    def task_names(self) -> list[str]: ...
    def reset(self, seed: int) -> np.ndarray: ...
    def step(
        self, action: Any, task: str | None = None
    ) -> tuple[np.ndarray, bool, float | None]: ...
    def reward(self, task: str, observation: Any, action: Any) -> float: ...
    def bodies(self, observation: Any) -> list[tuple[str, float, float, float, float, float]]: ...

class Model:
    kind: str
    dims: tuple[int, int] | None
    def __init__(self, kind: str, config: str = "{}") -> None: ...
    def fit(self, x: Any, y: Any) -> str: ...
    def predict(self, x: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    def calibrate(
        self, x: Any, y: Any, config: str = "{}", epistemic_only: bool = True
    ) -> str: ...
    def config_json(self) -> str: ...
    def state_json(self) -> str: ...
    @staticmethod
    def from_state_json(state: str) -> Model: ...

class Run:
    env: str
    metrics_json: str
    config_json: str
    seconds: float
    log: str | None
    log_seconds: float
    def model(self) -> Model: ...

def explore_builtin(
    env: Env, layers: Layers = [], log: str | PathLike[str] | None = None, progress: bool = True
) -> Run: ...
def explore_python(
    env: Any,
    name: str,
    observation_bounds: tuple[list[float], list[float]],
    action_bounds: tuple[list[float], list[float]],
    dt: float,
    layers: Layers = [],
    eval_inputs: Any = None,
    eval_targets: Any = None,
    log: str | PathLike[str] | None = None,
    progress: bool = True,
    episode_steps: int | None = None,
) -> Run: ...
def robust_config(layers: Layers = []) -> str:
    """The robustness settings (JSON): the defaults with `layers` merged over them."""

def robust_run(
    experiment: str,
    layers: Layers = [],
    methods: list[str] = ["ars", "cem", "ga"],
    seeds: int = 3,
    first_seed: int = 0,
    log: str | PathLike[str] | None = None,
    progress: bool = True,
) -> tuple[str, str, str]:
    """Markdown, JSON and CSV of one `rfx robust` experiment."""

class RlAgent:
    """A trained ``rfx rl`` agent (an agent file in memory)."""

    observation_dim: int
    discrete_actions: int | None
    observation_std: np.ndarray
    @staticmethod
    def load(path: str) -> RlAgent: ...
    @staticmethod
    def from_json(text: str) -> RlAgent: ...
    def save(self, path: str) -> None: ...
    def config(self) -> str: ...
    def to_json(self) -> str: ...
    def act(self, observations: np.ndarray) -> np.ndarray: ...
    def attack(
        self,
        epsilons: list[float],
        evaluation: str = "{}",
        seed: int = 0,
        progress: bool = True,
        worlds: ExternalWorlds | None = None,
    ) -> str: ...

class ExternalWorlds:
    """A Gymnasium environment's factory and spaces: the worlds of an ``rfx.rl`` run."""

    def __init__(
        self,
        factory: Any,
        name: str,
        observation_bounds: tuple[list[float], list[float]],
        horizon: int,
        dt: float,
        discrete: int | None = None,
        action_bounds: tuple[list[float], list[float]] | None = None,
    ) -> None: ...

def rl_config(layers: Layers = []) -> str: ...
def rl_train(
    layers: Layers = [],
    log: str | None = None,
    progress: bool = True,
    worlds: ExternalWorlds | None = None,
) -> tuple[RlAgent, str, str, str | None]: ...
def rl_compare(
    layers: Layers = [],
    algorithms: list[str] = ["ppo", "a-ppo", "dqn", "ddqn"],
    seeds: int = 11,
    first_seed: int = 0,
    p_attack: list[float] = [],
    log: str | None = None,
    progress: bool = True,
) -> tuple[str, str, str]: ...

class Sweep:
    def __init__(self, source: str, spec_json: str) -> None: ...
    @property
    def name(self) -> str: ...
    def points_json(self) -> str: ...
    def run(self, index: int, out: str | PathLike[str]) -> tuple[str, bool]: ...
    def table(self, out: str | PathLike[str]) -> SweepTable: ...

class SweepTable:
    @property
    def finished(self) -> int: ...
    def records_json(self) -> str: ...
    def add(self, index: int, record_json: str) -> None: ...
    def write(self) -> str: ...
