"""rfx: reward-free exploration of dynamical systems.

The engine is written in Rust (``rfx._rfx``); this package is its Python face.
"""

from rfx._rfx import __version__, environments

__all__ = ["__version__", "environments"]
