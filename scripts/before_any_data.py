"""The model before any data (the reference's episode 0), per model and seed, as a CSV.

    cargo build --release --bin rfx
    python3 scripts/before_any_data.py > results/before_any_data.csv

For each model of the pendulum's default preset (`ensemble`, LeCun-normal weights; `gp`,
`sparse-gp`), the `fast` preset's ensemble (`ensemble-fast`, He-uniform weights), and the
reference implementation's own network (`examples/configs/pendulum_reference.toml`) with
either initialisation (`ensemble-reference`: He-uniform, the `fast` preset's;
`ensemble-reference-lecun`: LeCun-normal, the default's and the reference's), seeds 0-2, one short `rfx explore` run is made only to read its
`before_any_data`: Σ_j σ_ep,j of the untrained model (the ensemble's members drawn from the
seed behind identity normalisers; a GP's prior) on each evaluation set, in raw units. The
value does not depend on the episodes, so the runs are one episode of a few steps.
Columns: model, seed, set, max_sigma, mean_sigma.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RFX = ROOT / "target" / "release" / "rfx"

REFERENCE = ROOT / "examples" / "configs" / "pendulum_reference.toml"
# (label, model, config file, preset)
RUNS = [(model, model, None, "default") for model in ("ensemble", "gp", "sparse-gp")] + [
    ("ensemble-fast", "ensemble", None, "fast"),
    ("ensemble-reference", "ensemble", REFERENCE, "fast"),
    ("ensemble-reference-lecun", "ensemble", REFERENCE, "default"),
]


def before_any_data(model: str, seed: int, config: Path | None, preset: str,
                    tmp: Path) -> list[dict]:
    out = tmp / f"{model}_{seed}.json"
    args = [str(RFX), "explore", "--preset", preset, "--env", "pendulum", "--model", model,
            "--episodes", "1",
            "--steps", "10", "--zero-shot-every", "0", "--seed", str(seed), "--no-log",
            "--out", str(out)]
    if config is not None:
        args += ["--config", str(config)]
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    (run,) = json.loads(out.read_text())
    return run["before_any_data"]


def main() -> None:
    writer = csv.writer(sys.stdout, lineterminator="\n")
    writer.writerow(["model", "seed", "set", "max_sigma", "mean_sigma"])
    with tempfile.TemporaryDirectory() as tmp:
        for label, model, config, preset in RUNS:
            for seed in range(3):
                for row in before_any_data(model, seed, config, preset, Path(tmp)):
                    writer.writerow([label, seed, row["set"], repr(row["max_sigma"]),
                                     repr(row["mean_sigma"])])


if __name__ == "__main__":
    main()
