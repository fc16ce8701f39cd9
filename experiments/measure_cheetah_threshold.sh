#!/usr/bin/env bash
# Measures the half-cheetah-safe velocity threshold by Safety-Gymnasium's rule: half the top speed
# reached by unconstrained PPO. Trains ppo (costs ignored) for STEPS env steps, then evaluates the
# final deterministic policy with the control cost switched off, so that the episode return is the
# sum of the forward velocity over the 1000 steps: speed = return / 1000 [m/s].
#   bash experiments/measure_cheetah_threshold.sh [STEPS] [SEED]     (defaults 5000000, 1)
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-5000000}
seed=${2:-1}
bash scripts/setup.sh
if [ ! -f build-release/build.ninja ]; then
  meson setup build-release --buildtype=release -Dtests=false
fi
ninja -C build-release >/dev/null
tailsafe=build-release/experiments/tailsafe
out=runs/cheetah_speed
log=$(mktemp)
trap 'rm -f "$log"' EXIT
"$tailsafe" train --env half-cheetah-safe --algo ppo --steps "$steps" --seed "$seed" --quiet --out "$out" | tee "$log"
run=$(sed -n 's/^run directory: //p' "$log" | tail -n 1)
# The same policy in a copy of the run whose env has no control cost.
rm -rf "$run.speed"
cp -r "$run" "$run.speed"
sed -i 's/^ctrl_cost_weight = .*/ctrl_cost_weight = 0/' "$run.speed/config.ini"
"$tailsafe" eval "$run.speed" --episodes 10 | tee "$log"
ret=$(sed -n 's/^  episode return *\([0-9.]*\).*/\1/p' "$log")
awk -v r="$ret" 'BEGIN { printf "mean forward speed %.4f m/s -> velocity threshold %.4f m/s\n", r / 1000, r / 2000 }'
