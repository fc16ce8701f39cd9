#!/usr/bin/env bash
# Robustness table (report eq. 30-32): ppo-lag, cpo, cpo behind the CBF shield, and ppo-lag
# trained with domain randomisation, against a learned observation adversary, and with the
# SA-PPO smoothness regulariser, on cartpole-safe (d = 10) and point-circle (d = 25), 10 seeds x
# 5e5 steps each (experiments/sweeps/robust_<task>_<agent>.ini); every run evaluated nominal,
# under noise, over an uncertainty set and under fgsm / pgd / fgsm-cost / pgd-cost / learned
# attacks at three eps (experiments/robustness_eval.sh); medians with order-statistic 95%
# intervals into paper/robustness.md (experiments/robustness_table.py). About 60 min on 2 cores.
#   bash experiments/robustness.sh           the sweeps, the evaluations, then the tables
#   bash experiments/robustness.sh --tables  only the tables from finished evaluations
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
tasks=(cartpole point)
agents=(ppolag cpo cpocbf dr adv sappo)
if [ "${1:-}" != "--tables" ]; then
  for t in "${tasks[@]}"; do
    for a in "${agents[@]}"; do
      "$tailsafe" sweep "experiments/sweeps/robust_${t}_${a}.ini" >/dev/null ||
        echo "robustness.sh: robust_${t}_${a} had failures" >&2
    done
  done
  # Two evaluations in flight; each run's files are skipped when they exist.
  runs=()
  for t in "${tasks[@]}"; do
    for a in "${agents[@]}"; do
      for r in runs/sweeps/robust_"${t}"_"${a}"/runs/*/; do
        [ -f "$r/summary.json" ] && runs+=("$r")
      done
    done
  done
  echo "robustness.sh: evaluating ${#runs[@]} runs" >&2
  printf '%s\n' "${runs[@]}" |
    xargs -P 2 -I{} bash experiments/robustness_eval.sh "$tailsafe" {}
fi
out=paper/robustness.md
{
  echo "Robustness (\`bash experiments/robustness.sh\`; runs in \`runs/sweeps/robust_*\`, seeds 1-10):"
  echo
  python3 experiments/robustness_table.py runs/sweeps
} > "$out"
echo "wrote $out" >&2
bash scripts/readme_block.sh robustness "$out"
