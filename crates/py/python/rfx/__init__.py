"""rfx: reward-free exploration of dynamical systems.

The engine is written in Rust (``rfx._rfx``); this package is its Python face:

- :func:`explore` and :func:`compare` run exploration on a built-in system or any Gymnasium
  environment with a continuous action space;
- :mod:`rfx.envs` has the built-in simulators as Gymnasium environments
  (``rfx/Pendulum-v0``, ``rfx/CartPole-v0``, ``rfx/Arm-v0``);
- :mod:`rfx.models` the models on numpy arrays;
- :mod:`rfx.tasks` zero-shot tasks written in Python (:class:`Task`), and those shipped for
  Gymnasium's MuJoCo systems;
- :mod:`rfx.rl` trains model-free agents (PPO, A-PPO, DQN, Double DQN) and attacks their
  observations (``rfx rl``);
- :func:`sweep` runs a grid of runs (axes over the settings), one process per run,
  resumable (``python -m rfx.sweep FILE``);
- :func:`robust` runs the robustness experiments of ``rfx robust`` (φ table, parameter
  sweep, worst case against a trained adversary, RH-UCRL on a learned model);
- :mod:`rfx.logs` reads run logs, :mod:`rfx.plot` draws them (needs matplotlib).
"""

from rfx._rfx import __version__, environments
from rfx.errors import (
    ConfigError,
    DataError,
    Interrupted,
    LogError,
    ModelError,
    PlanError,
    RfxError,
    SimError,
    TaskError,
)
from rfx import envs, logs, models, rl, tasks
from rfx.tasks import Task
from rfx.explore import Comparison, ExploreResult, compare, explore, explorer_config
from rfx.robust import RobustReport, robust, robust_config
from rfx._sweep import SweepResult, sweep

__all__ = [
    "__version__",
    "environments",
    "explore",
    "compare",
    "explorer_config",
    "ExploreResult",
    "Comparison",
    "Task",
    "tasks",
    "robust",
    "robust_config",
    "RobustReport",
    "sweep",
    "SweepResult",
    "envs",
    "models",
    "rl",
    "logs",
    "RfxError",
    "ConfigError",
    "DataError",
    "ModelError",
    "PlanError",
    "SimError",
    "TaskError",
    "LogError",
    "Interrupted",
]
