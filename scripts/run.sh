#!/usr/bin/env bash
# Quick start, command 1: set up, build optimised, run the main job.
#
# The main job is the smallest real end-to-end run the framework has today: `tailsafe bench`,
# which builds the 2 x 64 tanh networks, times their forward/backward passes and a full
# PPO-Lagrangian minibatch update, and prints the figures. (It becomes the default cartpole-safe
# experiment once the tasks and algorithms land.)
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
if [ ! -f build-release/build.ninja ]; then
  meson setup build-release --buildtype=release -Dtests=false
fi
ninja -C build-release
exec build-release/experiments/tailsafe bench "$@"
