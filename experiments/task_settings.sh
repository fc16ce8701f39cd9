#!/usr/bin/env bash
# The measurements behind the task settings that are not measured elsewhere (TaskSettings() in
# experiments/runner/registry.cpp; point-circle's are under "the constrained learners against
# their limits" in the README):
#   pendulum, on-policy: algo.tanh_mean = false. ppo at its defaults (train.steps 200,000),
#   10 seeds, with the generic tanh-squashed mean and with the unsquashed one.
# Writes paper/task_settings.md (tailsafe table: IQM [95% stratified-bootstrap interval]).
#   bash experiments/task_settings.sh          about 1 minute on 2 cores
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
[ -f build-release/build.ninja ] || meson setup build-release --buildtype=release -Dtests=false
ninja -C build-release >/dev/null
tailsafe=$PWD/build-release/experiments/tailsafe
root=runs/task_settings
rm -rf "$root"
jobs=$(mktemp)
trap 'rm -f "$jobs"' EXIT
for tm in true false; do for s in 1 2 3 4 5 6 7 8 9 10; do
  echo "$tailsafe train --env pendulum --algo ppo --seed $s --quiet --out $root/pendulum_tanh_$tm --set algo.tanh_mean=$tm >/dev/null" >> "$jobs"
done; done
xargs -P 2 -I{} -d '\n' bash -c '{}' < "$jobs"
{
  echo "pendulum, ppo at its defaults (200,000 steps), 10 seeds, by algo.tanh_mean (the task setting: false):"
  echo
  "$tailsafe" table "$root/pendulum_tanh_true" "$root/pendulum_tanh_false" --group-by algo.tanh_mean
} > paper/task_settings.md
cat paper/task_settings.md
