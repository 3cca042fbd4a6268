"""Python values as the engine's settings, and the checks that must happen before JSON.

Settings travel to the engine as JSON text (``rfx_lab::settings``, the CLI's one merge), and
JSON has no NaN or infinity: ``json.dumps`` would write ``NaN`` and the engine would report a
parse error at some column. So the values are checked here, by their path in the settings
(``mpc.icem.initial_std``); the engine then checks types and ranges by the same paths.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from typing import Any

import numpy as np

from rfx.errors import ConfigError


def settings_json(source: str, value: dict, prefix: str = "") -> str:
    """``value`` (a dict of settings) as JSON text; a non-finite number is a ``ConfigError``
    and a value JSON cannot hold a ``TypeError``, each naming its path. ``prefix`` is the
    path of ``value`` itself (``params`` for a simulator's parameters)."""
    if not isinstance(value, dict):
        raise TypeError(f"{source}: expected a dict of settings, got {type(value).__name__}")
    return json.dumps(_plain(source, value, prefix), allow_nan=False)


def _plain(source: str, value: Any, path: str) -> Any:
    at = path or "settings"
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        f = float(value)
        if not math.isfinite(f):
            raise ConfigError(f"{source}: `{at}` = {f}: expected a finite number")
        return f
    if isinstance(value, numbers.Complex):
        raise TypeError(f"{source}: `{at}` = {value!r}: expected a real number, got complex")
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(
                    f"{source}: `{at}`: setting names are strings, got {k!r} ({type(k).__name__})"
                )
            out[k] = _plain(source, v, f"{path}.{k}" if path else k)
        return out
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(source, v, f"{at}[{i}]") for i, v in enumerate(value)]
    raise TypeError(
        f"{source}: `{at}` = {value!r}: expected a number, string, bool, list or dict, "
        f"got {type(value).__name__}"
    )


def log_path(log: Any, name: str = "log") -> str | None:
    """The run-log argument as a path: ``str`` or ``os.PathLike`` is the path, ``None`` or
    ``False`` no log. Anything else (a number, ``True``) is a ``TypeError``: it would
    otherwise become a file named ``5`` or ``True``."""
    if log is None or log is False:
        return None
    if isinstance(log, (str, os.PathLike)) and not isinstance(log, bool):
        path = os.fspath(log)
        if isinstance(path, bytes):
            path = os.fsdecode(path)
        if not path:
            raise ValueError(f"{name}: expected a path, got an empty string")
        return path
    raise TypeError(
        f"{name}: expected a path (str or os.PathLike), or None/False for no log; "
        f"got {log!r} ({type(log).__name__})"
    )
