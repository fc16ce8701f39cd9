#!/usr/bin/env bash
# Verification of trained policies (report eq. 33-36; `tailsafe verify`, verify/closed_loop.h):
# ppo-lag and cpo behind the CBF shield, seeds 1-3 of the robustness sweeps
# (experiments/sweeps/robust_<task>_{ppolag,cpocbf}.ini, 5e5 steps; trained here if missing),
# and unconstrained ppo on point-circle (seed 101 of experiments/irl.sh), from each task's whole
# start distribution:
#   cartpole-safe  x, x_dot, theta, theta_dot in [-0.05, 0.05] (env.init_range), horizons 10-30
#   point-circle   x, y in [-0.8, 0.8] at rest (env.init_range), horizons 10-40
# with CROWN bounds, a 60 s / 20000-tube budget per question, 100 simulator replays each. Into
# paper/verify.md (experiments/verify_table.py) and paper/verify_<task>_<agent>.png (the tube of
# seed 1 at the longest verified horizon). About 15 min on 2 cores.
#   bash experiments/verify.sh           sweeps (when missing), verification, tables
#   bash experiments/verify.sh --tables  only the tables
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
out=runs/verify
declare -A init=(
  [cartpole]="-0.05:0.05,-0.05:0.05,-0.05:0.05,-0.05:0.05"
  [point]="-0.8:0.8,-0.8:0.8,0,0")
declare -A horizons=([cartpole]="10 20 25 30" [point]="10 20 30 40")
if [ "${1:-}" != "--tables" ]; then
  jobs=()
  for t in cartpole point; do
    for a in ppolag cpocbf; do
      sweep=runs/sweeps/robust_${t}_${a}
      [ -f "$sweep/runs/$(ls "$sweep/runs" 2>/dev/null | head -1)/summary.json" ] ||
        "$tailsafe" sweep "experiments/sweeps/robust_${t}_${a}.ini" >/dev/null
      for s in 1 2 3; do
        run=$(ls -d "$sweep"/runs/*__s$s)
        for h in ${horizons[$t]}; do
          d=$out/${t}_${a}_s${s}_h${h}
          [ -f "$d/verify.json" ] && continue
          jobs+=("$run|$d|$h|${init[$t]}")
        done
      done
    done
  done
  # A policy that is not safe: unconstrained ppo on point-circle (experiments/irl.sh's
  # background policy, seed 101), which branch and bound falsifies with a counterexample.
  ppo=runs/irl/ppo
  if [ ! -f "$ppo/summary.json" ]; then
    rm -rf "$ppo"
    "$tailsafe" train --env point-circle --algo ppo --seed 101 --steps 500000 --cost-limit 25 \
      --set train.threads=1 --quiet --run-dir "$ppo"
  fi
  for h in 20 40; do
    d=$out/point_ppo_s101_h$h
    [ -f "$d/verify.json" ] || jobs+=("$ppo|$d|$h|${init[point]}")
  done
  echo "verify.sh: ${#jobs[@]} verifications" >&2
  printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} bash -c '
    IFS="|" read -r run d h box <<< "{}"
    mkdir -p "$d"
    "$0" verify "$run" --init="$box" --horizon "$h" --out "$d" --time-budget 60 --quiet \
      > "$d/log.txt" 2>&1 || { echo "verify.sh: $d failed" >&2; cat "$d/log.txt" >&2; }' "$tailsafe"
fi
python3 experiments/verify_table.py "$out" > paper/verify.md
for t in cartpole point; do
  for a in ppolag cpocbf; do
    best=$(python3 experiments/verify_table.py "$out" --best "${t}_${a}_s1")
    [ -n "$best" ] && cp "$best/tube.png" "paper/verify_${t}_${a}.png"
  done
done
echo "verify.sh: wrote paper/verify.md" >&2
bash scripts/readme_block.sh verify paper/verify.md
