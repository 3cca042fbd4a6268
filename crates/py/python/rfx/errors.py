"""The exceptions rfx raises.

Every error of the engine is an :class:`RfxError`. Errors about values the caller passed are
also :class:`ValueError` (``ConfigError``, ``DataError``), so generic handlers keep working.
A size that needs more memory than the machine has (or whose allocation fails) raises
:class:`MemoryLimitError`, also a ``MemoryError``, before anything large is allocated.
Bad arrays (wrong shape, NaN, non-numeric) raise plain ``ValueError`` / ``TypeError`` naming
the expected shape and dtype. An exception raised inside a Python environment during a run
comes back unchanged, not wrapped. Whatever stops ``rfx.explore`` after it finished episodes,
the exception carries them as ``result`` (an ``ExploreResult``).
"""

from __future__ import annotations

__all__ = [
    "RfxError",
    "ConfigError",
    "DataError",
    "ModelError",
    "PlanError",
    "TaskError",
    "SimError",
    "LogError",
    "Interrupted",
    "MemoryLimitError",
]


class RfxError(Exception):
    """Base class of every rfx error."""


class ConfigError(RfxError, ValueError):
    """An invalid setting or an unknown name (the message lists the valid choices)."""


class DataError(RfxError, ValueError):
    """Data of the wrong size, non-finite values or no data at all."""


class ModelError(RfxError):
    """A model that is not fitted or whose numerics failed."""


class PlanError(RfxError):
    """The planner could not produce an action (every candidate's value was NaN)."""


class TaskError(RfxError, ValueError):
    """A task's reward function (``rfx.Task``) raised, or returned something other than one
    finite reward per row; the message names the task, and the function's own exception is
    the ``__cause__``."""


class SimError(RfxError):
    """A simulator failed, or was stepped after its episode ended."""


class LogError(RfxError):
    """A run log that cannot be created, written or read: not MCAP, truncated, corrupt or
    from a newer rfx."""


class Interrupted(RfxError):
    """A run was stopped by its caller; what it collected so far is saved in its log."""


class MemoryLimitError(RfxError, MemoryError):
    """A size setting (episodes × steps, an ensemble's layers, a planner's population …) that
    would need more memory than this machine has, overflows, or whose allocation failed; the
    message names the settings, the memory needed and the memory available."""
