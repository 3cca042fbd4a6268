#!/usr/bin/env bash
# Where a command's time goes, by kind of work: `perf record` (the cpu-clock software event, which
# works in VMs without hardware counters), then its samples summed over symbol groups: faer's GEMM
# micro-kernels, the networks' element-wise loops under pulp's dispatch (activations, variance
# head, exponentials), the rest of the model, the planner (iCEM, colored noise, rollout), memory
# copies, the kernel, and everything else. BENCHMARKS.md's roofline quotes it.
#
#   bash bench/profile.sh target/release/examples/mpc_step --population 500 --iterations 5
#   RAYON_NUM_THREADS=1 bash bench/profile.sh target/release/rfx explore --episodes 2 --no-log
set -euo pipefail
[ $# -gt 0 ] || { echo "usage: bench/profile.sh COMMAND [ARGS...]" >&2; exit 2; }
data=$(mktemp /tmp/rfx-profile.XXXXXX)
trap 'rm -f "$data"' EXIT
perf record -q -e cpu-clock -o "$data" -- "$@" >/dev/null
perf report -i "$data" --no-children --sort symbol --stdio 2>/dev/null |
  awk '
    /^ *[0-9.]+%/ {
      share = $1; sub("%", "", share)
      sym = $0; sub(/^ *[0-9.]+% +\[[^]]*\] +/, "", sym)
      if (sym ~ /gemm|millikernel/) group = "GEMM (faer micro-kernels)"
      else if (sym ~ /pulp::/) group = "element-wise loops (pulp dispatch: swish, head, exp)"
      else if (sym ~ /rfx_core::model|Mlp|Ensemble|Workspace/) group = "model, other"
      else if (sym ~ /rfx_core::plan|icem|Icem|ColoredNoise|Rollout|objective/) group = "planner (iCEM, rollout)"
      else if (sym ~ /memmove|memcpy|memset/) group = "memory copies"
      else if ($0 ~ /\[k\]/) group = "kernel"
      else group = "other"
      total[group] += share
    }
    END { for (g in total) printf "%6.1f %%  %s\n", total[g], g }
  ' | sort -rn
