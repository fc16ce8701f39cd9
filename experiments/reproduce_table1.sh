#!/usr/bin/env bash
# Reproduces the report's Table 1 and its cost-limit ablation on the four tasks (issue 14):
# trains the campaign of experiments/table1_campaign.sh (resumable sweeps in runs/table1_tasks/)
# and writes, per task, into paper/:
#   table1_<task>.md / .tex      ppo, ppo-lag, ppo-pid, cpo, cpo + cbf, dppo-lag at d = 10
#   ablation_<task>.md / .tex    cpo at d = 5, 10, 20 and ppo (no constraint)
#   table1_<task>_curves.png     learning curves per row (IQM over seeds, 95% bootstrap bands)
#   table1_<task>_bars.png       final return and cost per row with 95% intervals
# Cells: interquartile mean [95% stratified-bootstrap interval] over seeds (tailsafe table), and
# the seeds within the limit with a Wilson interval.
#
#   bash experiments/reproduce_table1.sh           the full campaign (about 2.5 hours on 2 cores)
#   bash experiments/reproduce_table1.sh --quick   20,000 steps, 2 seeds: checks the pipeline
#   bash experiments/reproduce_table1.sh --tables  only the tables and figures from finished runs
# Without --quick it also copies the tables into the README (scripts/table1_readme.sh).
set -euo pipefail
cd "$(dirname "$0")/.."

suffix=""
root=runs/table1_tasks
train=1
case "${1:-}" in
  "") ;;
  --quick) suffix="_quick"; root=runs/table1_tasks_quick ;;
  --tables) train=0 ;;
  *) echo "reproduce_table1.sh: unknown option '$1' (--quick, --tables or nothing)" >&2; exit 2 ;;
esac
if [ "$train" -eq 1 ]; then
  bash experiments/table1_campaign.sh ${1:+"$1"}
else
  ninja -C build-release >/dev/null
fi
tailsafe=build-release/experiments/tailsafe
mkdir -p paper

# The ablation's rows in the order cpo d = 5, 10, 20, then ppo (Markdown or LaTeX on stdin).
order_rows() {
  python3 -c '
import re, sys
lines = sys.stdin.read().splitlines()
row = lambda l: re.match(r"^(\| )?(cpo|ppo) / ([0-9.]+) ", l)
rows = [l for l in lines if row(l)]
rows.sort(key=lambda l: (row(l).group(2) != "cpo", float(row(l).group(3))))
it = iter(rows)
print("\n".join(next(it) if row(l) else l for l in lines))'
}

for task in cartpole point cheetah drone; do
  dir="$root/$task"
  [ -d "$dir/main" ] || { echo "reproduce_table1.sh: no runs in $dir yet" >&2; continue; }
  main=("$dir/main")
  [ -d "$dir/shield" ] && main+=("$dir/shield")
  for fmt in md latex; do
    ext=$fmt; [ "$fmt" = latex ] && ext=tex
    "$tailsafe" table "${main[@]}" --format "$fmt" --group-by train.algo,shield.name \
      > "paper/table1_$task$suffix.$ext"
    # The ablation: cpo at every limit and ppo (the "none" row), from the ablation and main runs.
    [ -d "$dir/ablation" ] || continue
    "$tailsafe" table "$dir/ablation" "$dir/main" --format "$fmt" \
      --group-by train.algo,train.cost_limit \
      | grep -v -E '^(\| )?(ppo-lag|ppo-pid|dppo-lag) ' | order_rows > "paper/ablation_$task$suffix.$ext"
  done
  "$tailsafe" plot "${main[@]}" --group-by train.algo,shield.name --smooth 5 \
    --out "paper/table1_${task}_curves$suffix.png" >/dev/null
  "$tailsafe" plot "${main[@]}" --kind bars --group-by train.algo,shield.name \
    --out "paper/table1_${task}_bars$suffix.png" >/dev/null
  echo "wrote paper/table1_$task$suffix.{md,tex}, paper/ablation_$task$suffix.{md,tex}, paper/table1_${task}_{curves,bars}$suffix.png" >&2
done
# The README's copy of the tables (checked by `meson test table1-doc`).
if [ -z "$suffix" ]; then bash scripts/table1_readme.sh; fi
