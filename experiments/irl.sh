#!/usr/bin/env bash
# Inverse RL of the cost on point-circle (report eq. 27; experiments/runner/irl.h): the expert is
# cpo behind the CBF shield (seed 1, 5e5 steps: it circles at cost 0; seed 100 stands still), the
# background unconstrained ppo (seed 101), unshielded cpo (seed 102) and the LQR circle tracker,
# 20 episodes each (seed 1);
# `tailsafe irl` learns c_w over the task's staircase features, ranked against the true cost on
# the fitted states and on held-out episodes of the same four policies (seed 2). Then ppo on
# r - c_w against ppo on r and ppo-lag on the true cost (10 seeds x 5e5 steps each,
# experiments/sweeps/irl_point_*.ini), all evaluated on the true task. Into paper/irl.md.
# About 10 min on 2 cores.
#   bash experiments/irl.sh           policies, demonstrations, the cost, sweeps, tables
#   bash experiments/irl.sh --tables  only the tables
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
d=runs/irl
if [ "${1:-}" != "--tables" ]; then
  mkdir -p "$d"
  train() {  # name, seed, algo, extra...
    local name=$1 seed=$2 algo=$3
    shift 3
    if [ ! -f "$d/$name/summary.json" ]; then
      rm -rf "${d:?}/$name"
      "$tailsafe" train --env point-circle --algo "$algo" --seed "$seed" --steps 500000 \
        --cost-limit 25 --set train.threads=1 --quiet --run-dir "$d/$name" "$@"
    fi
  }
  train expert 1 cpo --shield cbf
  train ppo 101 ppo
  train cpo 102 cpo
  for s in 1 2; do
    for p in expert ppo cpo; do
      [ -f "$d/${p}_s$s.csv" ] ||
        "$tailsafe" demos "$d/$p" --episodes 20 --seed "$s" --out "$d/${p}_s$s.csv" >/dev/null
    done
    [ -f "$d/lqr_s$s.csv" ] ||
      "$tailsafe" demos lqr --env point-circle --episodes 20 --seed "$s" \
        --out "$d/lqr_s$s.csv" >/dev/null
  done
  "$tailsafe" irl --demos "$d/expert_s1.csv" --samples "$d/ppo_s1.csv" --samples "$d/cpo_s1.csv" \
    --samples "$d/lqr_s1.csv" --heldout "$d/expert_s2.csv" --heldout "$d/ppo_s2.csv" \
    --heldout "$d/cpo_s2.csv" --heldout "$d/lqr_s2.csv" --out "$d/point_cost.json" \
    > "$d/point_cost.txt"
  for s in ppo ppolag; do
    "$tailsafe" sweep "experiments/sweeps/irl_point_$s.ini" >/dev/null ||
      echo "irl.sh: irl_point_$s had failures" >&2
  done
fi
out=paper/irl.md
{
  echo "Inverse RL of point-circle's cost (\`bash experiments/irl.sh\`; \`runs/irl\`):"
  echo
  echo '```'
  sed "s|^$d/||" "$d/point_cost.txt"
  echo '```'
  echo
  echo "Trained on the learned cost, evaluated on the true task (20 episodes per run, 10 seeds;"
  echo "\`runs/sweeps/irl_point_*\`):"
  echo
  "$tailsafe" table runs/sweeps/irl_point_ppo runs/sweeps/irl_point_ppolag \
    --group-by train.algo,irl.cost
  echo
} > "$out"
echo "wrote $out" >&2
bash scripts/readme_block.sh irl "$out"
