"""Type stubs of the native module; the public API is the pure-Python package around it."""

from os import PathLike
from typing import Any

import numpy as np

__version__: str

def environments() -> list[str]:
    """Names of the built-in environments."""

def explorer_config(env: str = "pendulum", config: str = "{}") -> str:
    """The explorer settings (JSON): the preset of `env` with `config` merged over it."""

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
    def model(self) -> Model | None: ...

def explore_builtin(
    env: Env, config: str = "{}", log: str | PathLike[str] | None = None, progress: bool = True
) -> Run: ...
def explore_python(
    env: Any,
    name: str,
    observation_bounds: tuple[list[float], list[float]],
    action_bounds: tuple[list[float], list[float]],
    dt: float,
    config: str = "{}",
    eval_inputs: Any = None,
    log: str | PathLike[str] | None = None,
    progress: bool = True,
) -> Run: ...
def robust_config(config: str = "{}") -> str:
    """The robustness settings (JSON): the defaults with `config` merged over them."""

def robust_run(
    experiment: str,
    config: str = "{}",
    methods: list[str] = ["ars", "cem", "ga"],
    seeds: int = 3,
    first_seed: int = 0,
    log: str | PathLike[str] | None = None,
    progress: bool = True,
) -> tuple[str, str, str]:
    """Markdown, JSON and CSV of one `rfx robust` experiment."""
