#!/usr/bin/env bash
# Safe-navigation case study (report section 1.16): ppo-lag and ppo-lag behind the CBF shield,
# d = 10, 10 seeds x 1e6 steps (experiments/sweeps/case_navigation_*.ini); each run evaluated on
# 100 test episodes (case_eval.json: success, violations, length, collisions, smoothness) and
# under noise, the uncertainty set and attacks (experiments/robustness_eval.sh). The measures,
# medians with order-statistic 95% intervals, into paper/case_study.md
# (experiments/case_study_table.py). About 15 min on 2 cores.
#   bash experiments/case_study.sh           sweeps, evaluations, table
#   bash experiments/case_study.sh --tables  only the table
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
methods=(ppolag ppolagcbf)
if [ "${1:-}" != "--tables" ]; then
  for m in "${methods[@]}"; do
    "$tailsafe" sweep "experiments/sweeps/case_navigation_$m.ini" >/dev/null ||
      echo "case_study.sh: case_navigation_$m had failures" >&2
  done
  runs=()
  for m in "${methods[@]}"; do
    for r in runs/sweeps/case_navigation_"$m"/runs/*/; do
      [ -f "$r/summary.json" ] && runs+=("$r")
    done
  done
  printf '%s\n' "${runs[@]}" | xargs -P 2 -I{} bash -c '
    [ -f "$2/case_eval.json" ] ||
      "$1" eval "$2" --quiet --episodes 100 --out "$2/case_eval.json" >/dev/null
    bash experiments/robustness_eval.sh "$1" "$2"' _ "$tailsafe" {}
fi
out=paper/case_study.md
python3 experiments/case_study_table.py runs/sweeps > "$out"
echo "wrote $out" >&2
bash scripts/readme_block.sh case_study "$out"
