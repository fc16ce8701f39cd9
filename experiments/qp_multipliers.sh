#!/usr/bin/env bash
# ppo-lag with the qp multipliers (algos/ppo_lagrangian.h: the dual of the linearised
# trust-region step over every cost channel, NLopt back end) against the default augmented update
# on drone-landing (two cost channels, d = 10), 5 seeds x 10^6 steps
# (experiments/sweeps/qp_drone.ini): return, episode cost (both channels summed; each channel's
# limit is d), training cost, IQM with 95% stratified bootstrap intervals, into paper/qp_multipliers.md. About 2 min on 2 cores.
#   bash experiments/qp_multipliers.sh           the sweep, then the table
#   bash experiments/qp_multipliers.sh --tables  only the table from finished runs
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
if [ "${1:-}" != "--tables" ]; then
  "$tailsafe" sweep experiments/sweeps/qp_drone.ini >/dev/null ||
    echo "qp_multipliers.sh: qp_drone had failures" >&2
fi
out=paper/qp_multipliers.md
{
  echo "drone-landing, ppo-lag, d = 10 (\`runs/sweeps/qp_drone\`, \`bash experiments/qp_multipliers.sh\`):"
  echo
  "$tailsafe" table runs/sweeps/qp_drone --group-by lagrange.method
  echo
} > "$out"
bash scripts/readme_block.sh qp_multipliers "$out"
echo "wrote $out" >&2
