"""The learned dynamics models on numpy arrays.

    gp = rfx.models.GaussianProcess(noise_variance=0.01)
    gp.fit(X, Y)                       # X: (n, d_in), Y: (n, d_out)
    mean, epistemic, aleatoric = gp.predict(Xq)
    cal = gp.calibrate(X_held_out, Y_held_out)

Settings are the engine's (``rfx explore --print-config`` shows them under ``[model.*]``),
passed as keyword arguments; an unknown one raises :class:`rfx.ConfigError` listing the
valid names. Arrays may be float64 or float32, C- or F-ordered; a C-ordered float64 array is
read without a copy. Fitting and prediction release the GIL. Models pickle with their full
state (settings and fitted parameters).
"""

from __future__ import annotations

import json
from typing import Any, NamedTuple

import numpy as np

from rfx import _rfx
from rfx._settings import settings_json

__all__ = ["Prediction", "GaussianProcess", "SparseGaussianProcess", "Ensemble", "Model"]


class Prediction(NamedTuple):
    """Per query row and output: the mean and the two standard deviations."""

    mean: np.ndarray
    epistemic_std: np.ndarray
    aleatoric_std: np.ndarray


class Model:
    """A model of one family; use the subclasses."""

    kind: str = ""

    def __init__(self, **config: Any) -> None:
        self._native = _rfx.Model(self.kind, settings_json(self.kind, config))
        self.fit_report: dict | None = None

    @classmethod
    def _wrap(cls, native: Any) -> "Model":
        sub = {c.kind: c for c in (GaussianProcess, SparseGaussianProcess, Ensemble)}[native.kind]
        model = sub.__new__(sub)
        model._native = native
        model.fit_report = None
        return model

    @property
    def config(self) -> dict:
        """The full settings."""
        return json.loads(self._native.config_json())

    @property
    def fitted(self) -> bool:
        return self._native.dims is not None

    def fit(self, X: Any, Y: Any) -> "Model":
        """Fits on inputs ``X`` (n, d_in) and targets ``Y`` (n, d_out); returns ``self``."""
        self.fit_report = json.loads(self._native.fit(X, Y))
        return self

    def predict(self, X: Any) -> Prediction:
        """``(mean, epistemic_std, aleatoric_std)``, each of shape (n, d_out)."""
        return Prediction(*self._native.predict(X))

    def calibrate(self, X: Any, Y: Any, *, epistemic_only: bool = True, **config: Any) -> dict:
        """Calibrates the epistemic std on held-out ``(X, Y)``; returns the calibration
        (``alpha`` per output, coverage and calibration error before and after).

        With ``epistemic_only`` (the explorer's choice) the predictive ignores the aleatoric
        std, so ``alpha`` makes ``|y − μ| ≤ α σ_ep`` hold at the intended rate. ``config`` are
        the calibration settings (``method="scale"|"isotonic"|"none"``, ``alpha_min``, …).
        """
        return json.loads(
            self._native.calibrate(X, Y, settings_json("calibration", config), epistemic_only)
        )

    def __getstate__(self) -> dict:
        return {"state": self._native.state_json(), "fit_report": self.fit_report}

    def __setstate__(self, state: dict) -> None:
        self._native = _rfx.Model.from_state_json(state["state"])
        self.fit_report = state.get("fit_report")

    def __repr__(self) -> str:
        dims = self._native.dims
        what = f"fitted {dims[0]} -> {dims[1]}" if dims else "not fitted"
        return f"{type(self).__name__}({what})"


class GaussianProcess(Model):
    """Exact GP, one per output, hyperparameters by marginal likelihood."""

    kind = "gp"


class SparseGaussianProcess(Model):
    """Variational sparse GP (Titsias) with greedily chosen inducing points."""

    kind = "sparse-gp"


class Ensemble(Model):
    """Probabilistic ensemble of MLPs (mean and variance heads)."""

    kind = "ensemble"
