#!/usr/bin/env bash
# Environment for the comparison benchmarks in bench/ (not part of the CI test command):
# a separate virtualenv with Gymnasium, plus a release build of the rfx CLI.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null || PYTHON=python3
[ -x bench/.venv/bin/python ] || "$PYTHON" -m venv bench/.venv
bench/.venv/bin/python -m pip install --quiet --upgrade pip
bench/.venv/bin/python -m pip install --quiet -r bench/requirements.txt
cargo build --release --locked --bin rfx
