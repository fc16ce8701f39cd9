#!/usr/bin/env bash
# Reproduces the report's Table 1 (ppo, ppo-lag, cpo on cartpole-safe) and the cost-limit
# ablation (ppo-lag with d = 5, 10, 20, and unconstrained ppo), 5 seeds each, and writes
# Markdown and LaTeX tables (mean +- std over seeds) into paper/.
#
#   bash experiments/reproduce_table1.sh           1,000,000 env steps per run (~6 min on 2 cores)
#   bash experiments/reproduce_table1.sh --quick   50,000 steps per run, 2 seeds: checks the pipeline
#
# The CPO + shield row: cpo with --shield cbf (shields/cbf.h). Runs go to runs/table1/ and
# runs/ablation/; a finished run directory is kept, so delete them to rerun from scratch.
set -euo pipefail
cd "$(dirname "$0")/.."

steps=1000000
seeds="1 2 3 4 5"
suffix=""
if [ "${1:-}" = "--quick" ]; then
  steps=50000
  seeds="1 2"
  suffix="_quick"
elif [ -n "${1:-}" ]; then
  echo "reproduce_table1.sh: unknown option '$1' (use --quick or nothing)" >&2
  exit 2
fi

bash scripts/setup.sh
if [ ! -f build-release/build.ninja ]; then
  meson setup build-release --buildtype=release -Dtests=false
fi
ninja -C build-release >/dev/null
tailsafe=build-release/experiments/tailsafe
out1=runs/table1$suffix
out2=runs/ablation$suffix
mkdir -p "$out1" "$out2" paper

run() {  # out algo seed extra...
  local out=$1 algo=$2 seed=$3
  shift 3
  echo "[$(date +%H:%M:%S)] $algo seed $seed $* -> $out" >&2
  "$tailsafe" train --env cartpole-safe --algo "$algo" --seed "$seed" --steps "$steps" --quiet --out "$out" "$@" >/dev/null
}

for seed in $seeds; do
  for algo in ppo ppo-lag cpo; do run "$out1" "$algo" "$seed"; done
  run "$out1" cpo "$seed" --shield cbf  # CPO with the CBF shield in training and evaluation
  for d in 5 10 20; do run "$out2" ppo-lag "$seed" --cost-limit "$d"; done
done

for fmt in md latex; do
  ext=$fmt; [ "$fmt" = latex ] && ext=tex
  "$tailsafe" table "$out1" --format "$fmt" --group-by train.algo,shield.name > "paper/table1$suffix.$ext"
  # The unconstrained row of the ablation is Table 1's ppo (the same runs).
  "$tailsafe" table "$out2" "$out1" --format "$fmt" --group-by train.algo,train.cost_limit \
    | grep -v -e '^| ppo-lag / 25 ' -e '^| cpo ' -e '^cpo' -e '^ppo-lag / 25 ' > "paper/ablation$suffix.$ext"
done
"$tailsafe" plot "$out1" --out "paper/table1_curves$suffix.pdf" >/dev/null
"$tailsafe" plot "$out1" --out "paper/table1_curves$suffix.png" >/dev/null
"$tailsafe" plot "$out1" --kind bars --group-by train.algo,shield.name --out "paper/table1_bars$suffix.png" >/dev/null
echo "wrote paper/table1_curves$suffix.{pdf,png}, paper/table1_bars$suffix.png" >&2
echo "wrote paper/table1$suffix.md, paper/table1$suffix.tex, paper/ablation$suffix.md, paper/ablation$suffix.tex" >&2
cat "paper/table1$suffix.md" "paper/ablation$suffix.md"
