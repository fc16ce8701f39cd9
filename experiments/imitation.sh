#!/usr/bin/env bash
# Behaviour cloning (report eq. 26) against training cost: ppo-lag on cartpole-safe (d = 10, 5e5
# steps) and safe-navigation (d = 10, 1e6 steps), from scratch, pretrained (2000 BC steps), with
# the BC regulariser (beta = 0.1), or both, 10 seeds each (experiments/sweeps/imitation_*.ini).
# Demonstrations: cartpole-safe's LQR expert; on safe-navigation a ppo-lag run behind the CBF
# shield trained here first (seed 100, 1e6 steps). Tables (IQM [95% interval]; "training cost"
# is the cost paid while learning) into paper/imitation.md. About 15 min on 2 cores.
#   bash experiments/imitation.sh           demonstrations, sweeps, tables
#   bash experiments/imitation.sh --tables  only the tables
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
if [ "${1:-}" != "--tables" ]; then
  mkdir -p runs/demos
  [ -f runs/demos/cartpole_lqr.csv ] ||
    "$tailsafe" demos lqr --env cartpole-safe --episodes 20 --seed 100 \
      --out runs/demos/cartpole_lqr.csv
  if [ ! -f runs/demos/navigation_expert/summary.json ]; then
    rm -rf runs/demos/navigation_expert
    "$tailsafe" train --env safe-navigation --algo ppo-lag --shield cbf --seed 100 \
      --steps 1000000 --cost-limit 10 --set train.threads=1 --quiet \
      --run-dir runs/demos/navigation_expert
  fi
  [ -f runs/demos/navigation_expert.csv ] ||
    "$tailsafe" demos runs/demos/navigation_expert --episodes 20 --seed 100 \
      --out runs/demos/navigation_expert.csv
  for p in cartpole navigation; do
    "$tailsafe" sweep "experiments/sweeps/imitation_$p.ini" >/dev/null ||
      echo "imitation.sh: imitation_$p had failures" >&2
  done
fi
out=paper/imitation.md
{
  for p in cartpole navigation; do
    case "$p" in
      cartpole) title="cartpole-safe, ppo-lag, d = 10, 5e5 steps; demonstrations: LQR" ;;
      navigation) title="safe-navigation, ppo-lag, d = 10, 1e6 steps; demonstrations: ppo-lag + cbf" ;;
    esac
    echo "$title (\`runs/sweeps/imitation_$p\`, \`bash experiments/imitation.sh\`):"
    echo
    "$tailsafe" table "runs/sweeps/imitation_$p" --group-by bc.pretrain_steps,bc.coef
    echo
  done
} > "$out"
echo "wrote $out" >&2
bash scripts/readme_block.sh imitation "$out"
