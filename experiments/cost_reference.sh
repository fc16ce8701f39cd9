#!/usr/bin/env bash
# dppo-lag's cost reference (issue 12, point-circle collapse): the episode form of the CVaR
# advantage (default) against the per-state form, on point-circle (d = 25) and cartpole-safe
# (d = 10), 10 seeds each, and on point-circle the episode form with the PID and Adam-ascent dual
# updates and with zero advantages for cost-free rollouts. Tables with per-seed values go to
# paper/cost_reference.md. About 40 min on 2 cores.
#   bash experiments/cost_reference.sh           the sweeps of experiments/sweeps/reference_*.ini
#   bash experiments/cost_reference.sh --tables  only the tables from finished runs
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
[ -f build-release/build.ninja ] || meson setup build-release --buildtype=release -Dtests=false
ninja -C build-release >/dev/null
tailsafe=build-release/experiments/tailsafe
parts=(point point_duals point_zero cartpole)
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
    esac
    echo "$title (\`runs/sweeps/reference_$p\`):"
    echo
    "$tailsafe" table "runs/sweeps/reference_$p" --group-by "$keys"
    echo
    "$tailsafe" table "runs/sweeps/reference_$p" --group-by "$keys" --stat seeds | cut -d'|' -f1-5,7,10
    echo
  done
} > "$out"
echo "wrote $out" >&2
