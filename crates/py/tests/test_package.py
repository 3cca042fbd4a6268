import re
import tomllib
from pathlib import Path

import rfx

ROOT = Path(__file__).resolve().parents[3]


def test_version_matches_the_workspace():
    workspace = tomllib.loads((ROOT / "Cargo.toml").read_text())
    assert rfx.__version__ == workspace["workspace"]["package"]["version"]
    assert re.fullmatch(r"\d+\.\d+\.\d+", rfx.__version__)


def test_environments_are_the_built_in_ones():
    assert rfx.environments() == ["pendulum", "cartpole", "arm"]
