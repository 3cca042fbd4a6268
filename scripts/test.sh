#!/usr/bin/env bash
# Every check CI runs: formatting, clippy, the Rust tests, the Python module and its tests.
# Needs only Rust and Python 3.11; Python packages go into the project-local .venv.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy (all crates, all targets, warnings are errors)"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "cargo test"
cargo test --locked

# The README's main job at its own 10 episodes (in the test build): it prints `ok` only when
# OpAX beats random on σ, true error and the zero-shot swing-up, else exits 1. Not fewer: after
# 5 episodes OpAX's error is still above random's in some seeds (the main job's seed 0 among
# them, docs/results/sample-efficiency.md), after 10 it is below in every seed measured.
step "the main job: cargo run --example pendulum_opax"
cargo run --locked --quiet --example pendulum_opax

step "Python module into .venv"
PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null || PYTHON=python3
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r crates/py/requirements-test.txt
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" \
  .venv/bin/maturin develop --quiet --locked -m crates/py/Cargo.toml

step "pytest"
.venv/bin/python -m pytest -q crates/py/tests
