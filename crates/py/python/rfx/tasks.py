"""Zero-shot tasks for any system: rewards written in Python, planned on the learned model.

A task is a reward the user writes as a vectorised function of batches::

    def reach(obs, act):                      # obs (n, d_obs), act (n, d_act)
        return -np.linalg.norm(obs[:, 8:10], axis=1) - (act**2).sum(axis=1)   # (n,)

    result = rfx.explore(env="Reacher-v5", tasks=[rfx.Task("reach", reach, returns="env")])
    result.returns("reach")                   # per evaluated episode, on the true environment

After every ``zero_shot_every``-th exploration episode (and the last) the planner of
``zero_shot_mpc`` (``zero_shot_planner``: the mean model, or pessimistic over the calibrated
set) maximises the function over the learned model alone, and the plan runs on a separate
instance of the environment for ``zero_shot_steps`` steps (a foreign system's preset: its
whole episode). The return is the function's rewards summed (``returns="task"``) or the
environment's own rewards (``returns="env"``: for tasks whose function stands in for the
environment's reward, as the shipped tasks do where the paper scores with it).

The planner calls the function once per look-ahead step per iCEM iteration, with every
candidate's row in one batch; the GIL is held only while it runs. A function that raises,
returns another shape than ``(n,)`` or a non-finite reward stops the run with a
:class:`rfx.errors.TaskError` naming the task (its own exception as ``__cause__``); every
function is called once on two rows before the run starts, so a wrong signature fails at once.

Gymnasium's MuJoCo systems come with tasks (:func:`shipped`), used when ``tasks`` is not given:
Reacher-v5 ``reach``, Swimmer-v5 and HalfCheetah-v5 ``run-forward``/``run-backward`` (the
paper's cheetah pair), InvertedPendulum-v5 ``balance``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any, Callable

import numpy as np

__all__ = ["Task", "shipped", "RETURNS"]

#: Where a task's return comes from on the true environment.
RETURNS = ("task", "env")


@dataclass(frozen=True)
class Task:
    """A zero-shot task: ``reward(observations (n, d_obs), actions (n, d_act)) -> (n,)``.

    ``returns``: ``"task"`` scores the true episode with ``reward``, ``"env"`` with the
    environment's own reward. ``env``: the environment the task is solved on (a Gymnasium id
    or instance, in the task's start configuration); by default a separate instance of the
    explored one, made from its spec.
    """

    name: str
    reward: Callable[[np.ndarray, np.ndarray], Any]
    returns: str = "task"
    env: Any = None

    def __post_init__(self):
        from rfx.errors import ConfigError

        if not isinstance(self.name, str) or not self.name.strip():
            raise ConfigError(f"Task: name = {self.name!r}: expected a non-empty string")
        if not callable(self.reward):
            raise TypeError(
                f"Task '{self.name}': reward must be a function of (observations, actions), "
                f"got {type(self.reward).__name__}"
            )
        if self.returns not in RETURNS:
            raise ConfigError(
                f"Task '{self.name}': returns = {self.returns!r}: expected one of "
                f"{', '.join(RETURNS)}"
            )


def _squared(act: np.ndarray) -> np.ndarray:
    return np.square(act).sum(axis=1)


def _reacher_reach(obs, act):
    # The environment's reward: the fingertip's distance to the target (obs[8:10] is
    # fingertip − target in the plane), and the control cost, both of weight 1.
    return -np.linalg.norm(obs[:, 8:10], axis=1) - _squared(act)


def _velocity(obs, act, *, index: int, sign: float, ctrl: float):
    # The root's forward velocity is observed (qvel[0]); the environment's reward is the same
    # velocity measured over the frame, less the control cost.
    return sign * obs[:, index] - ctrl * _squared(act)


def _velocity_task(index: int, sign: float, ctrl: float):
    # A partial of a module-level function, not a closure: it pickles into compare's workers.
    return partial(_velocity, index=index, sign=sign, ctrl=ctrl)


def _inverted_pendulum_balance(obs, act):
    # The environment pays 1 per step while |θ| ≤ 0.2 rad: a smooth stand-in that is 1 upright
    # and 0 at the limit, with the cart kept near the middle of its rail.
    return 1.0 - np.square(obs[:, 1] / 0.2) - 0.01 * np.square(obs[:, 0])


def shipped(env_id: str) -> list[Task]:
    """The tasks rfx ships for a Gymnasium id (any version of the four systems); ``[]`` for
    other systems."""
    family = env_id.split("-v")[0] if isinstance(env_id, str) else ""
    if family == "Reacher":
        return [Task("reach", _reacher_reach, returns="env")]
    if family == "Swimmer":
        # Observation: 3 angles then qvel, so qvel[0] is index 3; control cost 1e-4.
        return [Task("run-forward", _velocity_task(3, 1.0, 1e-4), returns="env"),
                Task("run-backward", _velocity_task(3, -1.0, 1e-4))]
    if family == "HalfCheetah":
        # Observation: qpos[1:] (8) then qvel, so qvel[0] is index 8; control cost 0.1.
        return [Task("run-forward", _velocity_task(8, 1.0, 0.1), returns="env"),
                Task("run-backward", _velocity_task(8, -1.0, 0.1))]
    if family == "InvertedPendulum":
        return [Task("balance", _inverted_pendulum_balance, returns="env")]
    return []
