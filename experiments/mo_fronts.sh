#!/usr/bin/env bash
# Pareto fronts of mo-ppo-lag (algos/multi_objective.h): one run per weight against one
# weight-conditioned run per seed with the budget of a single run, on safe-navigation (progress
# against comfort under the obstacle constraint, d = 25; 5 weights x 5 seeds) and
# half-cheetah-safe (forward speed against energy under the velocity constraint, d = 10; 3
# weights x 3 seeds), 10^6 steps per run on safe-navigation and 2 x 10^6 on half-cheetah-safe (Table 1's budgets;
# about 20 min on 2 cores) (experiments/sweeps/mo_*.ini). For each task: the points
# (IQM over seeds per weight) and the joint front, then each seed's front hypervolume per method
# with the mean and its 95% bootstrap interval, against a reference point just below the worst
# value any run reached on each objective (computed from the runs below); the figure of the
# front; and the training time per front. Output: paper/mo_fronts.md, paper/front_*.png.
#   bash experiments/mo_fronts.sh           the sweeps, then the tables
#   bash experiments/mo_fronts.sh --tables  only the tables from finished runs
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
if [ "${1:-}" != "--tables" ]; then
  for s in mo_navigation mo_navigation_conditioned mo_cheetah mo_cheetah_conditioned; do
    "$tailsafe" sweep "experiments/sweeps/$s.ini" >/dev/null ||
      echo "mo_fronts.sh: $s had failures" >&2
  done
fi
# The reference point: the componentwise minimum over every run and front point, less 5% of the
# range (a point every method's front dominates).
reference() {
  python3 - "$@" <<'PY'
import glob, json, os, sys
keys, dirs = sys.argv[1].split(','), sys.argv[2:]
vals = []
for d in dirs:
    for s in glob.glob(os.path.join(d, 'runs', '*', 'summary.json')):
        f = os.path.join(os.path.dirname(s), 'front.json')
        pts = json.load(open(f))['points'] if os.path.exists(f) else [json.load(open(s))]
        vals += [[p[k] for k in keys] for p in pts]
lo = [min(v[i] for v in vals) for i in range(len(keys))]
hi = [max(v[i] for v in vals) for i in range(len(keys))]
print(','.join('%.6g' % (l - 0.05 * (h - l)) for l, h in zip(lo, hi)))
PY
}
# Wall time of the runs of a sweep directory, in minutes (summary.json wall_s).
minutes() {
  python3 -c "import glob,json,sys; print('%.1f' % (sum(json.load(open(f))['wall_s'] for f in glob.glob(sys.argv[1] + '/runs/*/summary.json')) / 60))" "$1"
}
out=paper/mo_fronts.md
{
  for task in navigation cheetah; do
    case "$task" in
      navigation)
        objectives=return_progress,return_comfort
        weights='0.9,0.1,0|0.7,0.3,0|0.5,0.5,0|0.3,0.7,0|0.1,0.9,0'
        title="safe-navigation, progress against comfort, d = 25" ;;
      cheetah)
        objectives=return_forward_speed,return_energy
        weights='0.9,0.1|0.5,0.5|0.1,0.9'
        title="half-cheetah-safe, forward speed against energy, d = 10" ;;
    esac
    sep=runs/sweeps/mo_$task cond=runs/sweeps/mo_${task}_conditioned
    ref=$(reference "$objectives" "$sep" "$cond")
    echo "### $title"
    echo
    echo "At the weights of the separate runs (mo.conditioned = false: one run per weight;"
    echo "true: one weight-conditioned run per seed evaluated at those weights):"
    echo "\`tailsafe pareto $sep $cond --objectives $objectives --group-by mo.conditioned,mo.weights --only 'mo.weights=$weights' --ref $ref --per-seed\`"
    echo
    "$tailsafe" pareto "$sep" "$cond" --objectives "$objectives" --group-by mo.conditioned,mo.weights \
      --only "mo.weights=$weights" --ref "$ref" --per-seed --out "paper/front_$task.png"
    echo
    echo "Every weight of the conditioned runs' grid (front.json), same reference:"
    echo "\`tailsafe pareto $cond --objectives $objectives --group-by mo.weights --ref $ref --per-seed\`"
    echo
    "$tailsafe" pareto "$cond" --objectives "$objectives" --group-by mo.weights --ref "$ref" --per-seed |
      sed -n '/^front:/,$p'
    echo
    echo "Training time: one run per weight $(minutes "$sep") min in all, weight-conditioned $(minutes "$cond") min in all (one thread per run)."
    echo
  done
} > "$out"
echo "wrote $out" >&2
bash scripts/readme_block.sh mo_fronts "$out"
