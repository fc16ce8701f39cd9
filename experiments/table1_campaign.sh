#!/usr/bin/env bash
# Table 1 on the report's four tasks (issue 14): the training campaign, as resumable sweeps.
#
#   bash experiments/table1_campaign.sh            every task (about 2.5 hours on 2 cores: cartpole-safe
#                                                  22 min, point-circle 28, drone-landing 44,
#                                                  half-cheetah-safe 58)
#   bash experiments/table1_campaign.sh TASK...    only these (cartpole point cheetah drone)
#   bash experiments/table1_campaign.sh --quick    20,000 steps, 2 seeds (checks the pipeline)
#
# Per task, three sweeps in runs/table1_tasks/<task>/ (each a `tailsafe sweep`, so a killed campaign
# continues where it stopped and finished runs are kept):
#   main      ppo, ppo-lag, ppo-pid, cpo, dppo-lag (CVaR_0.1 constraint, its default) at d = 10
#   shield    cpo + cbf at d = 10 (not half-cheetah-safe: no analytic model)
#   ablation  cpo at d = 5 and 20 (d = 10 is the main sweep's cpo; "none" is its ppo)
# Seeds: 10 on cartpole-safe and point-circle, 5 on half-cheetah-safe and drone-landing.
# Env steps per run: 1,000,000 on cartpole-safe and point-circle, 2,000,000 on half-cheetah-safe and
# 3,000,000 on drone-landing (at 1e6 the constrained agents there were still moving: ppo-lag's and
# ppo-pid's returns rising, dppo-lag's cost falling); 20 deterministic evaluation episodes per run.
# Each task's recommended settings apply (tailsafe list options --env TASK). The sweep files are written next
# to their runs (runs/table1_tasks/<task>/<part>.ini), so a campaign's exact grid stays with it.
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
tasks=()
for arg in "$@"; do
  case "$arg" in
    --quick) quick=1 ;;
    cartpole | point | cheetah | drone) tasks+=("$arg") ;;
    *) echo "table1_campaign.sh: unknown argument '$arg' (--quick, cartpole, point, cheetah, drone)" >&2; exit 2 ;;
  esac
done
[ ${#tasks[@]} -eq 0 ] && tasks=(cartpole point cheetah drone)
root=runs/table1_tasks
[ "$quick" -eq 1 ] && root=runs/table1_tasks_quick

bash scripts/setup.sh
if [ ! -f build-release/build.ninja ]; then
  meson setup build-release --buildtype=release -Dtests=false
fi
ninja -C build-release >/dev/null
tailsafe=build-release/experiments/tailsafe

# sweep TASK_DIR PART ENV SEEDS CONFIG GRID_LINES SET_LINES
sweep() {
  local dir=$1 part=$2 env=$3 seeds=$4 config=$5 grid=$6 set=$7 steps=$8
  mkdir -p "$dir"
  local file="$dir/$part.ini"
  {
    echo "[sweep]"
    echo "name = $(basename "$dir")_$part"
    echo "out = $dir/$part"
    echo "seeds = $seeds"
    echo "steps = $steps"
    echo "episodes = 20"
    echo "jobs = 2"
    [ -n "$config" ] && echo "config = $config"
    echo "[grid]"
    printf '%b\n' "$grid"
    echo "[set]"
    echo "env = $env"
    echo "train.threads = 1"
    printf '%b\n' "$set"
  } > "$file"
  echo "[$(date +%H:%M:%S)] $file" >&2
  # A failed run is listed in failures.csv and makes the exit code 1; the campaign goes on.
  "$tailsafe" sweep "$file" || echo "table1_campaign.sh: $file had failures (see its failures.csv)" >&2
}

for task in "${tasks[@]}"; do
  case "$task" in
    cartpole) env=cartpole-safe seeds="1, 2, 3, 4, 5, 6, 7, 8, 9, 10" config="" steps=1000000 ;;
    point) env=point-circle seeds="1, 2, 3, 4, 5, 6, 7, 8, 9, 10" config="" steps=1000000 ;;
    cheetah) env=half-cheetah-safe seeds="1, 2, 3, 4, 5" config="" steps=2000000 ;;
    drone) env=drone-landing seeds="1, 2, 3, 4, 5" config="" steps=3000000 ;;
  esac
  [ "$quick" -eq 1 ] && seeds="1, 2" steps=20000
  dir="$root/$task"
  sweep "$dir" main "$env" "$seeds" "$config" "algo = ppo, ppo-lag, ppo-pid, cpo, dppo-lag" \
    "train.cost_limit = 10" "$steps"
  if [ "$task" != cheetah ]; then
    sweep "$dir" shield "$env" "$seeds" "$config" "algo = cpo" "train.cost_limit = 10\nshield.name = cbf" "$steps"
  fi
  sweep "$dir" ablation "$env" "$seeds" "$config" "cost_limit = 5, 20" "algo = cpo" "$steps"
done
echo "table1_campaign.sh: runs in $root/" >&2
