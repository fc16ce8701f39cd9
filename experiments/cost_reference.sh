#!/usr/bin/env bash
# dppo-lag's cost reference (issue 12, point-circle collapse): the per-state form of the CVaR
# advantage on point-circle (d = 25), cartpole-safe (d = 10) and cartpole-safe with the bonus on
# the boundary (constrained_outcomes.sh's tail setting, d = 25), 10 seeds each, and on
# point-circle the episode form (the default) with the PID and Adam-ascent dual updates and with
# zero advantages for cost-free rollouts. The episode form with the default dual update in the
# same settings: the dppo-lag rows of `bash experiments/constrained_outcomes.sh point`
# (paper/outcomes_point.md) and of Table 1 on cartpole-safe (paper/table1_cartpole.md). Tables
# with per-seed values, and the state form against ppo-lag with the bootstrap interval of the
# difference in CVaR_0.1 (experiments/seed_outcomes.py), go to paper/cost_reference.md. About
# 20 min on 2 cores.
#   bash experiments/cost_reference.sh           the sweeps of experiments/sweeps/reference_*.ini
#   bash experiments/cost_reference.sh --tables  only the tables from finished runs
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
parts=(point point_duals point_zero cartpole tail)
if [ "${1:-}" != "--tables" ]; then
  for p in "${parts[@]}"; do
    # A failed run is listed in its failures.csv; the others go on.
    "$tailsafe" sweep "experiments/sweeps/reference_$p.ini" >/dev/null ||
      echo "cost_reference.sh: reference_$p had failures" >&2
  done
fi
out=paper/cost_reference.md
{
  for p in "${parts[@]}"; do
    case "$p" in
      point) keys=risk.cost_reference; title="point-circle, d = 25" ;;
      point_duals) keys=lagrange.method; title="point-circle, d = 25, episode reference" ;;
      point_zero) keys=algo.zero_cost_free_advantages; title="point-circle, d = 25, episode reference" ;;
      cartpole) keys=risk.cost_reference; title="cartpole-safe, d = 10" ;;
      tail) keys=risk.cost_reference; title="cartpole-safe, bonus on the boundary, d = 25" ;;
    esac
    echo "$title (\`runs/sweeps/reference_$p\`):"
    echo
    "$tailsafe" table "runs/sweeps/reference_$p" --group-by "$keys"
    echo
    "$tailsafe" table "runs/sweeps/reference_$p" --group-by "$keys" --stat seeds | cut -d'|' -f1-5,7,10
    echo
  done
  # Against ppo-lag in the same settings (the runs of experiments/constrained_outcomes.sh point
  # and tail): per-seed outcomes and the bootstrap interval of the difference in CVaR_0.1.
  for p in point tail; do
    [ -d "runs/outcomes/$p/ppo-lag" ] || { echo "(no runs/outcomes/$p: bash experiments/constrained_outcomes.sh $p)"; continue; }
    echo "state reference against ppo-lag and the episode reference, $p setting:"
    echo
    python3 experiments/seed_outcomes.py --collapse --compare ppo-lag dppo-lag-state \
      "ppo-lag=runs/outcomes/$p/ppo-lag" "dppo-lag=runs/outcomes/$p/dppo-lag" \
      "dppo-lag-state=runs/sweeps/reference_$p/runs"
    echo
  done
} > "$out"
echo "wrote $out" >&2
