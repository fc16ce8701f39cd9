#!/usr/bin/env bash
# One short animation per task for the README (`tailsafe render`): the trained agents of
# experiments/verify.sh (cartpole-safe ppo-lag and point-circle cpo + cbf of the robustness
# sweeps, safe-navigation and drone-landing ppo-lag, seed 1) and a ppo-lag half-cheetah-safe run
# (seed 1, 10^6 steps, d = 25; trained here into runs/render if missing). Into
# paper/render_<task>.gif. Needs the runs of experiments/verify.sh.
#   bash experiments/render_gifs.sh            (TAILSAFE=path/to/tailsafe: another binary)
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=${TAILSAFE:-$(bash scripts/release_build.sh)}
cheetah=runs/render/cheetah_ppolag_s1
if [ ! -f "$cheetah/summary.json" ]; then
  rm -rf "$cheetah"
  "$tailsafe" train --env half-cheetah-safe --algo ppo-lag --seed 1 --steps 1000000 \
    --cost-limit 25 --set train.threads=1 --quiet --run-dir "$cheetah" >/dev/null
fi
declare -A runs=(
  [cartpole-safe]=$(ls -d runs/sweeps/robust_cartpole_ppolag/runs/*__s1)
  [point-circle]=$(ls -d runs/sweeps/robust_point_cpocbf/runs/*__s1)
  [half-cheetah-safe]=$cheetah
  [drone-landing]=runs/verify/train/drone_ppolag_s1
  [safe-navigation]=runs/verify/train/nav_ppolag_s1)
for task in cartpole-safe point-circle half-cheetah-safe drone-landing safe-navigation; do
  "$tailsafe" render "${runs[$task]}" --steps 150 --every 3 --size 320x240 \
    --out "paper/render_$task.gif"
done
