#!/usr/bin/env bash
# The roofline section's Rust measurements in one go (BENCHMARKS.md, "Roofline"): the cores'
# f32 peak, the ensemble's forward and epoch beside faer's GEMM on the same shapes, and the
# MPC steps, each command echoed before its output. Release builds of the examples first:
#
#   cargo build --release --examples
#   OUT=results/bench/roofline.txt bash bench/record.sh -- bash bench/roofline.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/examples
run() {
  echo "\$ $*"
  "$@"
  echo
}
run "$bin/fma_peak"
run "$bin/ensemble_timings"
run "$bin/mpc_step" --population 500 --elites 50 --iterations 5 --horizon 20 --members 5 --hidden 200,200,200 --decay 1
run "$bin/mpc_step" --population 500 --elites 50 --iterations 10 --horizon 20 --members 7 --hidden 256,256 --decay 1 --particles 10 --repeats 2
run "$bin/mpc_step" --population 100 --elites 10 --iterations 3 --horizon 15 --members 5 --hidden 64,64 --decay 1.25 --repeats 50
run "$bin/mpc_step" --strategy mean --population 200 --elites 20 --iterations 4 --horizon 20 --members 5 --hidden 64,64 --decay 1.25 --repeats 30
