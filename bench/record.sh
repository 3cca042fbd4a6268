#!/usr/bin/env bash
# Runs one comparison script of bench/ and keeps its raw output under results/bench/, headed by
# what a reader needs to weigh it: when, which commit, which CPU, which versions.
#
#   bash bench/record.sh rl_vs_sb3 --rounds 3        # -> results/bench/rl_vs_sb3.txt
#   OUT=results/bench/rl_vs_sb3_dqn.txt bash bench/record.sh rl_vs_sb3 --algorithms dqn
#   PY=.venv/bin/python bash bench/record.sh python_overhead   # a script that imports rfx itself
#   OUT=results/bench/sim_step.txt bash bench/record.sh -- cargo bench --bench sim_step
#
# With `--` first, the rest is any command (a criterion bench, a Rust timing tool), recorded
# the same way; OUT is then required.
#
# The script's own output is kept unedited after the header; a failed run keeps what it
# printed and exits with the script's status.
set -euo pipefail
cd "$(dirname "$0")/.."
name=${1:?usage: bench/record.sh SCRIPT [ARGS...] | bench/record.sh -- COMMAND [ARGS...]}
shift
py=${PY:-bench/.venv/bin/python}
if [ "$name" = "--" ]; then
  [ $# -gt 0 ] || { echo "bench/record.sh: -- needs a command" >&2; exit 2; }
  out=${OUT:?bench/record.sh: set OUT=results/bench/NAME.txt for a command}
  command=("$@")
else
  script="bench/$name.py"
  [ -f "$script" ] || { echo "bench/record.sh: no $script" >&2; exit 2; }
  [ -x "$py" ] || { echo "bench/record.sh: run bash bench/setup.sh first (no $py)" >&2; exit 2; }
  out=${OUT:-results/bench/$name.txt}
  command=("$py" "$script" "$@")
fi
mkdir -p "$(dirname "$out")"
{
  echo "# command: ${command[*]}"
  echo "# date: $(date -u +%Y-%m-%dT%H:%M:%SZ)"
  echo "# commit: $(git rev-parse HEAD 2>/dev/null || echo unknown)$(git diff --quiet 2>/dev/null || echo ' (with uncommitted changes)')"
  echo "# cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), $(nproc) cores"
  echo "# rustc: $(rustc --version 2>/dev/null || echo unknown)"
  if [ -x "$py" ]; then
    echo "# python packages: $("$py" -m pip freeze 2>/dev/null | grep -iE '^(torch|numpy|scikit-learn|stable.baselines3|gymnasium|jax|jaxlib)==' | tr '\n' ' ')"
  fi
  echo "# load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
  echo
} > "$out"
status=0
"${command[@]}" 2>&1 | tee -a "$out" || status=$?
echo "# load average after: $(cut -d' ' -f1-3 /proc/loadavg)" >> "$out"
echo "bench/record.sh: wrote $out" >&2
exit "$status"
