#!/usr/bin/env bash
# Quick start, command 1: set up, build optimised, run the main job.
#
# The main job is the default experiment (experiments/configs/quickstart.ini): train a
# PPO-Lagrangian agent on cartpole-safe, evaluate it, print its reward/cost table, and leave a run
# directory under runs/ with config.ini, progress.csv, checkpoint.bin, summary.json and eval.json.
# Extra arguments go to `tailsafe train` (e.g. --seed 2 or --set train.steps=200000).
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
if [ ! -f build-release/build.ninja ]; then
  meson setup build-release --buildtype=release -Dtests=false
fi
ninja -C build-release

tailsafe=build-release/experiments/tailsafe
log=$(mktemp)
trap 'rm -f "$log"' EXIT
"$tailsafe" train --config experiments/configs/quickstart.ini --out runs "$@" | tee "$log"
run_dir=$(sed -n 's/^run directory: //p' "$log" | tail -n 1)
echo
"$tailsafe" eval "$run_dir"
