"""The built-in simulators as Gymnasium environments.

    env = gymnasium.make("rfx/Pendulum-v0")             # 200-step episodes
    env = rfx.envs.CartPole(task="balance", start="Upright", pole_mass=0.2)
    env = rfx.envs.Arm(task="hold", start="Random", damping=[0.05, 0.02])

Keyword arguments are the simulator's settings: any field of its ``params`` (``mass``,
``length``, ``gravity``, …) directly, and the others (``start``, ``noise``,
``randomization``, ``disturbance_bound``, ``substeps``, …) by their names; ``config`` takes a
whole settings dict (the arm's per-joint parameters, ``lengths``, ``masses``, ``damping``,
``max_torque``, are pairs). The reward is the chosen task's (``task=``; the pendulum's
``swing-up``/``keep-down``, the cart-pole's ``swing-up``/``balance``, the arm's
``reach``/``hold``). Observations and actions are float64; actions live in ``[-1, 1]`` and
are clipped.
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np

from rfx import _rfx
from rfx._settings import settings_json
from rfx.errors import ConfigError

__all__ = ["Pendulum", "CartPole", "Arm"]


class _RfxEnv(gym.Env):
    kind: str = ""
    default_task: str = ""
    view_half_width: float = 1.5
    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        *,
        task: str | None = None,
        render_mode: str | None = None,
        config: dict | None = None,
        **settings: Any,
    ) -> None:
        if config is not None and not isinstance(config, dict):
            raise TypeError(f"config: expected a dict of settings, got {type(config).__name__}")
        merged = dict(config or {})
        defaults = json.loads(_rfx.Env(self.kind).config_json())
        params = defaults["params"]
        for key, value in settings.items():
            if key in params:
                merged.setdefault("params", {})[key] = value
            elif key in defaults:
                merged[key] = value
            else:
                # The keywords are the parameters and the other settings together: name both.
                raise ConfigError(
                    f"{self.kind}: unknown setting {key}; valid: the parameters "
                    f"{', '.join(sorted(params))} and the settings "
                    f"{', '.join(sorted(k for k in defaults if k != 'params'))}"
                )
        self.native = _rfx.Env(self.kind, settings_json(self.kind, merged))
        self.task = task or self.default_task
        if self.task not in self.native.task_names():
            raise ConfigError(
                f"unknown task '{self.task}'; valid choices: {', '.join(self.native.task_names())}"
            )
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        low, high = self.native.observation_bounds()
        self.observation_space = gym.spaces.Box(np.array(low), np.array(high), dtype=np.float64)
        a_low, a_high = self.native.action_bounds()
        self.action_space = gym.spaces.Box(np.array(a_low), np.array(a_high), dtype=np.float64)
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self.native.dt))
        self._obs: np.ndarray | None = None

    @property
    def config(self) -> dict:
        """The simulator's full settings."""
        return json.loads(self.native.config_json())

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}")
        # The engine's episode seed comes from Gymnasium's generator: a seeded reset is
        # reproducible, and unseeded ones continue its stream.
        self._obs = self.native.reset(int(self.np_random.integers(0, 2**63 - 1)))
        return self._obs.copy(), {}

    def step(self, action):
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset before step")
        obs, terminated, reward = self.native.step(action, self.task)
        self._obs = obs
        return obs.copy(), float(reward), bool(terminated), False, {}

    def render(self):
        if self.render_mode != "rgb_array" or self._obs is None:
            return None
        return _draw(self.native.bodies(self._obs), self.view_half_width)


class Pendulum(_RfxEnv):
    """Gymnasium's ``Pendulum-v1`` on a rapier hinge; starts hanging down by default."""

    kind = "pendulum"
    default_task = "swing-up"
    view_half_width = 1.3


class CartPole(_RfxEnv):
    """A cart-pole on a rapier prismatic and revolute joint; starts hanging by default."""

    kind = "cartpole"
    default_task = "swing-up"
    view_half_width = 3.0


class Arm(_RfxEnv):
    """A planar two-link arm (a reacher) on two rapier hinges, horizontal; starts stretched
    along +x by default. Observation ``(cos q1, sin q1, cos q2, sin q2, q̇1, q̇2, x, y)``, two
    joint torques."""

    kind = "arm"
    default_task = "reach"
    view_half_width = 0.25


def _draw(bodies, half_width: float, size: int = 400) -> np.ndarray:
    """The bodies as filled boxes on a white square, x to the right and z up."""
    frame = np.full((size, size, 3), 255, dtype=np.uint8)
    px = (np.arange(size) + 0.5) / size * 2 * half_width - half_width
    x, z = np.meshgrid(px, -px)
    colours = [(40, 90, 200), (220, 120, 40), (60, 160, 80)]
    for k, (_, cx, cz, angle, width, height) in enumerate(bodies):
        dx, dz = x - cx, z - cz
        c, s = np.cos(angle), np.sin(angle)
        # Box axes in the x–z plane after a turn by `angle` about +y.
        u = dx * c - dz * s
        v = dx * s + dz * c
        inside = (np.abs(u) <= width / 2 + half_width / size) & (
            np.abs(v) <= height / 2 + half_width / size
        )
        frame[inside] = colours[k % len(colours)]
    return frame


gym.register(id="rfx/Pendulum-v0", entry_point="rfx.envs:Pendulum", max_episode_steps=200)
gym.register(id="rfx/CartPole-v0", entry_point="rfx.envs:CartPole", max_episode_steps=200)
gym.register(id="rfx/Arm-v0", entry_point="rfx.envs:Arm", max_episode_steps=200)
