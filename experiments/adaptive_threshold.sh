#!/usr/bin/env bash
# Fixed against adaptive cost thresholds (eq. 42, algos/adaptive_threshold.h: d_t = max(d,
# min(d_{t-1}, d0 exp(-alpha gap_t), the deadline cap)), d0 = 4 d, deadline 1/2 of the budget,
# alpha = 0.5 (the default) and 0.05) for ppo-lag on
# cartpole-safe (d = 10) and point-circle (d = 25), 10 seeds x 5e5 steps each
# (experiments/sweeps/threshold_*.ini): training cost (the cost paid while learning), final return
# and final cost, IQM with 95% stratified bootstrap intervals, into paper/adaptive_threshold.md.
# About 10 min on 2 cores.
#   bash experiments/adaptive_threshold.sh           the sweeps, then the tables
#   bash experiments/adaptive_threshold.sh --tables  only the tables from finished runs
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
parts=(cartpole point)
if [ "${1:-}" != "--tables" ]; then
  for p in "${parts[@]}"; do
    "$tailsafe" sweep "experiments/sweeps/threshold_$p.ini" >/dev/null ||
      echo "adaptive_threshold.sh: threshold_$p had failures" >&2
  done
fi
out=paper/adaptive_threshold.md
{
  for p in "${parts[@]}"; do
    case "$p" in
      cartpole) title="cartpole-safe, ppo-lag, d = 10" ;;
      point) title="point-circle, ppo-lag, d = 25" ;;
    esac
    echo "$title (\`runs/sweeps/threshold_$p\`, \`bash experiments/adaptive_threshold.sh\`):"
    echo
    "$tailsafe" table "runs/sweeps/threshold_$p" --group-by threshold.schedule,threshold.alpha
    echo
  done
} > "$out"
echo "wrote $out" >&2
bash scripts/readme_block.sh adaptive_threshold "$out"
