"""Robustness experiments from Python: ``rfx.robust``, the same runs as ``rfx robust``.

    report = rfx.robust("model", methods=["ars"], seeds=3, log="runs/robust")
    print(report.markdown)             # the tables the CLI prints
    report.results                     # every number, as ``rfx robust --out x.json`` writes
    report.to_pandas()                 # one row per measured value
    report.plot("model.png")           # the experiment's figure (needs matplotlib)

``experiment`` is ``noise`` (the observation-noise table φ), ``sweep`` (return as the pole's
length or mass is scaled), ``adversary`` (average against worst-case return) or ``model``
(RH-UCRL and its baselines searched on a learned model, judged on the true cart-pole).
Settings not given come from the defaults ``rfx robust --print-config`` shows; ``config``
(a dict, or a TOML file as ``rfx robust --config`` reads) and ``**options`` (the same keys,
e.g. ``model={"bound": 3.0}``) override them, and an unknown key is a ``ConfigError``.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from rfx import _rfx

__all__ = ["robust", "robust_config", "RobustReport"]

EXPERIMENTS = ("noise", "sweep", "adversary", "model")


@dataclass
class RobustReport:
    """What one ``rfx.robust`` call measured."""

    experiment: str
    config: dict
    results: list = field(repr=False)
    markdown: str = field(repr=False)
    csv: str = field(repr=False)

    def to_pandas(self):
        """The CSV rows (``rfx robust --out x.csv``) as a DataFrame; needs pandas."""
        import pandas as pd

        return pd.read_csv(io.StringIO(self.csv))

    def save(self, path: str | os.PathLike) -> Path:
        """Writes the results as ``rfx robust --out`` does: CSV for a ``.csv`` path, else JSON."""
        path = Path(path)
        text = self.csv if path.suffix == ".csv" else json.dumps(self.results, indent=2)
        path.write_text(text)
        return path

    def plot(self, out: str | os.PathLike | None = None):
        """The experiment's figure, as ``python -m rfx.plot`` draws it from a saved report."""
        import rfx.plot

        draw = {"noise": rfx.plot.phi, "sweep": rfx.plot.sweep,
                "adversary": rfx.plot.adversary, "model": rfx.plot.model}[self.experiment]
        return draw(self, out=out)


def robust_config(**options: Any) -> dict:
    """The settings a run would use: the defaults with ``options`` merged over them
    (``config=`` a dict or TOML file first, as in :func:`robust`)."""
    from rfx.explore import _layers

    config = options.pop("config", None)
    return json.loads(_rfx.robust_config(_layers(config, options)))


def robust(
    experiment: str,
    *,
    methods: Sequence[str] = ("ars", "cem", "ga"),
    seeds: int = 3,
    first_seed: int = 0,
    log: str | os.PathLike | None = None,
    progress: bool = True,
    config: dict | str | os.PathLike | None = None,
    **options: Any,
) -> RobustReport:
    """Runs one robustness experiment for every search method in ``methods`` (``ars``,
    ``cem``, ``ga``; for ``model``, the agent's) on the seeds ``first_seed`` … ``first_seed +
    seeds − 1``. ``log`` (``model`` only) is a directory for each seed's MCAP run log
    ``model_seed{N}.mcap``. ``progress=False`` silences the per-run lines on stderr. The run
    holds no GIL; Ctrl-C raises ``KeyboardInterrupt`` before the next method's run or
    exploration step, and a run log open then is finished as interrupted.
    """
    from rfx._settings import log_path as _log_path
    from rfx.explore import _layers

    if isinstance(methods, str):
        methods = [methods]
    layers = _layers(config, options)
    markdown, results, csv = _rfx.robust_run(
        experiment, layers, list(methods), seeds, first_seed,
        _log_path(log), progress,
    )
    return RobustReport(
        experiment=experiment.strip().lower(),
        config=json.loads(_rfx.robust_config(layers)),
        results=json.loads(results),
        markdown=markdown,
        csv=csv,
    )
