#!/usr/bin/env bash
# Verification of trained policies (report eq. 33-36; `tailsafe verify`, verify/closed_loop.h):
# ppo-lag and cpo behind the CBF shield, seeds 1-3 of the robustness sweeps
# (experiments/sweeps/robust_<task>_{ppolag,cpocbf}.ini, 5e5 steps; trained here if missing),
# and unconstrained ppo on point-circle (seed 101 of experiments/irl.sh), and ppo-lag at d = 10 on
# safe-navigation and drone-landing (seeds 1-3, 10^6 steps, as the case study and the qp
# comparison train it; trained here into runs/verify/train if missing), from each task's whole
# start distribution:
#   cartpole-safe    x, x_dot, theta, theta_dot in [-0.05, 0.05] (env.init_range), horizons 10-30
#   point-circle     x, y in [-0.8, 0.8] at rest (env.init_range), horizons 10-40
#   safe-navigation  x in -4 + [-0.2, 0.2], y in [-0.5, 0.5], at rest, t = 0, horizons 20-60
#   drone-landing    x, y in [-1, 1], z in [2, 2.5], roll, pitch in [-0.1, 0.1], at rest, rotors
#                    at hover thrust, horizons 3-10; and a small box in it (x, y in 0.5 +- 0.05,
#                    z in [2.2, 2.3], roll, pitch in [-0.01, 0.01]), horizons 5-25
# with CROWN bounds, a 60 s / 20000-tube budget per question, 100 simulator replays each. Into
# paper/verify.md (experiments/verify_table.py) and paper/verify_<task>_<agent>.png (the tube of
# seed 1 at the longest verified horizon). About 25 min on 2 cores.
#   bash experiments/verify.sh           sweeps (when missing), verification, tables
#   bash experiments/verify.sh --tables  only the tables
set -euo pipefail
cd "$(dirname "$0")/.."
tailsafe=$(bash scripts/release_build.sh)
out=runs/verify
hover=2.4525  # m g / 4 [N]
declare -A init=(
  [cartpole]="-0.05:0.05,-0.05:0.05,-0.05:0.05,-0.05:0.05"
  [point]="-0.8:0.8,-0.8:0.8,0,0"
  [nav]="-4.2:-3.8,-0.5:0.5,0,0,0"
  [drone]="-1:1,-1:1,2:2.5,0,0,0,-0.1:0.1,-0.1:0.1,0,0,0,0,$hover,$hover,$hover,$hover"
  [dronesmall]="0.45:0.55,0.45:0.55,2.2:2.3,0,0,0,-0.01:0.01,-0.01:0.01,0,0,0,0,$hover,$hover,$hover,$hover")
declare -A horizons=([cartpole]="10 20 25 30" [point]="10 20 30 40" [nav]="20 40 60"
  [drone]="3 5 10" [dronesmall]="5 10 25")
declare -A envname=([nav]=safe-navigation [drone]=drone-landing)
if [ "${1:-}" != "--tables" ]; then
  jobs=()
  for t in nav drone; do
    for s in 1 2 3; do
      run=$out/train/${t}_ppolag_s$s
      if [ ! -f "$run/summary.json" ]; then
        rm -rf "$run"
        "$tailsafe" train --env "${envname[$t]}" --algo ppo-lag --seed "$s" --steps 1000000 \
          --cost-limit 10 --set train.threads=1 --quiet --run-dir "$run"
      fi
      for q in $t $([ $t = drone ] && echo dronesmall); do
        for h in ${horizons[$q]}; do
          d=$out/${q}_ppolag_s${s}_h${h}
          [ -f "$d/verify.json" ] || jobs+=("$run|$d|$h|${init[$q]}")
        done
      done
    done
  done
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
for ta in cartpole_ppolag cartpole_cpocbf point_ppolag point_cpocbf nav_ppolag drone_ppolag; do
  best=$(python3 experiments/verify_table.py "$out" --best "${ta}_s1")
  [ -n "$best" ] && cp "$best/tube.png" "paper/verify_${ta}.png"
done
echo "verify.sh: wrote paper/verify.md" >&2
bash scripts/readme_block.sh verify paper/verify.md
