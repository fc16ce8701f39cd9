#!/usr/bin/env bash
# A drone that lands (issue 36): unconstrained ppo on drone-landing, 3 x 10^6 steps, seeds 1-5, by
# the weight w of the speed in the progress potential -(distance + w |v|) (env.speed_weight; 0 is
# the published distance progress), and w = 2 and 3 with a curriculum of start heights by randomisation
# (env.start_height = 0.3, env.start_height_range = 2.2: starts anywhere from 0.3 to 2.5 m)
# evaluated at the published start (2 + U(0, 0.5) m). Every run is evaluated with `tailsafe eval`
# (20 episodes of the mode, 500 of the stochastic policy); the table is
# experiments/seed_outcomes.py's with the success rates (a soft touchdown on the pad).
# Writes paper/drone_landing.md.
#   bash experiments/drone_landing.sh          about 40 minutes on 2 cores
#   WEIGHTS="0 3" bash experiments/drone_landing.sh   only these weights (no curriculum row)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
[ -f build-release/build.ninja ] || meson setup build-release --buildtype=release -Dtests=false
ninja -C build-release >/dev/null
tailsafe=${TAILSAFE:-$PWD/build-release/experiments/tailsafe}
root=runs/drone_landing
published="env.start_height=2 env.start_height_range=0.5"
jobs=$(mktemp)
trap 'rm -f "$jobs"' EXIT
# job DIR SEED EVAL_FILE EVAL_SET TRAIN_SET: train unless the run exists, then evaluate unless
# EVAL_FILE exists (a finished run is kept: delete runs/drone_landing to rerun).
job() {
  echo "d=\$(ls -d $1/*__s$2__* 2>/dev/null | head -n 1); \
if [ -z \"\$d\" ] || [ ! -f \"\$d/summary.json\" ]; then rm -rf \"\$d\"; \
$tailsafe train --env drone-landing --algo ppo --steps 3000000 --seed $2 --quiet --out $1 --set $5 >/dev/null || exit 1; \
d=\$(ls -d $1/*__s$2__* | head -n 1); fi; \
[ -f \"\$d/$3\" ] || $tailsafe eval \"\$d\" $4 >/dev/null" >> "$jobs"
}
groups=()
for w in ${WEIGHTS:-0 1 2 3 5}; do
  for s in 1 2 3 4 5; do job "$root/w$w" "$s" eval.json "" "env.speed_weight=$w"; done
  groups+=("w $w=$root/w$w")
done
if [ -z "${WEIGHTS:-}" ]; then
  for w in 2 3; do
    for s in 1 2 3 4 5; do
      job "$root/w${w}_curriculum" "$s" eval_start_height-2_start_height_range-0.5.json \
        "--set $published" "env.speed_weight=$w env.start_height=0.3 env.start_height_range=2.2"
    done
    groups+=("w $w, curriculum=$root/w${w}_curriculum")
  done
fi
xargs -P "${JOBS:-2}" -I{} -d '\n' bash -c '{}' < "$jobs"
# The curriculum's runs are judged at the published start: their eval.json is that evaluation.
for d in "$root"/w*_curriculum/*/; do
  [ -f "$d/eval_start_height-2_start_height_range-0.5.json" ] &&
    cp "$d/eval_start_height-2_start_height_range-0.5.json" "$d/eval.json"
done
{
  echo "drone-landing, ppo, 3 x 10^6 steps, seeds 1-5, by env.speed_weight w (\`bash experiments/drone_landing.sh\`):"
  echo
  python3 experiments/seed_outcomes.py --low-return --success "${groups[@]}"
} > paper/drone_landing.md
cat paper/drone_landing.md
