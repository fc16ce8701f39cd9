#!/usr/bin/env bash
# Risk-level sweep (issue 6): dppo-lag constrained on CVaR_alpha of the episode cost, alpha in
# {0.05, 0.1, 0.25, 0.5, 1.0}, on cartpole-safe and point-circle (experiments/sweeps/risk_cartpole.ini,
# risk_point.ini): return, mean cost and CVaR_0.1 of episode cost (100 evaluation episodes of the
# stochastic policy per run) against alpha,
# as tables (paper/risk_sweep.{md,tex,csv}) and a plot (paper/risk_sweep.{png,pdf}).
#
#   bash experiments/risk_sweep.sh           the sweep files as they are (3 seeds; ~6 min on 2 cores)
#   bash experiments/risk_sweep.sh --quick   20k steps, 1 seed, 5 episodes: checks the pipeline
#
# The sweep is resumable: finished runs are kept and never rerun.
set -euo pipefail
cd "$(dirname "$0")/.."

suffix=""
if [ "${1:-}" = "--quick" ]; then
  suffix="_quick"
elif [ -n "${1:-}" ]; then
  echo "risk_sweep.sh: unknown option '$1' (use --quick or nothing)" >&2
  exit 2
fi
tmpdir=$(mktemp -d)
trap 'rm -rf "$tmpdir"' EXIT
outs=()
for part in cartpole point; do
  sweep=experiments/sweeps/risk_$part.ini
  if [ -n "$suffix" ]; then
    sed -e 's/^seeds = .*/seeds = 1/' -e 's/^steps = .*/steps = 20000/' -e 's/^episodes = .*/episodes = 5/' \
      "$sweep" > "$tmpdir/risk_$part.ini"
    sweep=$tmpdir/risk_$part.ini
  fi
  outs+=("$sweep")
done
bash scripts/setup.sh
if [ ! -f build-release/build.ninja ]; then
  meson setup build-release --buildtype=release -Dtests=false
fi
ninja -C build-release >/dev/null
tailsafe=build-release/experiments/tailsafe
mkdir -p paper
dirs=()
for sweep in "${outs[@]}"; do
  out=runs/sweeps/$(basename "$sweep" .ini)$suffix
  "$tailsafe" sweep "$sweep" --out "$out" --jobs "$(nproc)"
  dirs+=("$out/runs")
done

for fmt in md latex csv; do
  ext=$fmt; [ "$fmt" = latex ] && ext=tex
  # mean +- std over its 3 seeds (the README quotes these cells)
  "$tailsafe" table "${dirs[@]}" --format "$fmt" --group-by train.env,risk.alpha --stat mean \
    --reps 100 > "paper/risk_sweep$suffix.$ext"
done

# Plot: one panel per metric against alpha (log scale), one line per env.
csv="paper/risk_sweep$suffix.csv"
python3 - "$csv" "paper/risk_sweep$suffix.dat" <<'PY'
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
head, rows = rows[0], rows[1:]
def pm(r, name):
    if name not in head: raise SystemExit("risk_sweep.sh: column %r missing in %s" % (name, sys.argv[1]))
    return r[head.index(name)].split(" +- ")
with open(sys.argv[2], "w") as out:
    for env in ("cartpole-safe", "point-circle"):
        out.write('"%s"\n' % env)
        for r in sorted(rows, key=lambda r: float(r[0].split(" / ")[1])):
            e, a = r[0].split(" / ")
            if e != env: continue
            out.write(" ".join([a] + pm(r, "return") + pm(r, "cost") + pm(r, "cost CVaR_0.1")) + "\n")
        out.write("\n\n")
PY
for term in png pdf; do
  if [ $term = png ]; then t="pngcairo size 1500,800"; else t="pdfcairo size 16cm,8.5cm"; fi
  gnuplot <<GP
set terminal $t font ",9"
set output "paper/risk_sweep$suffix.$term"
set multiplot layout 2,3
set logscale x
set xrange [0.04:1.25]
set xlabel "risk level alpha of the cost constraint"
set key top left
data = "paper/risk_sweep$suffix.dat"
do for [i=0:1] {
  env = i == 0 ? "cartpole-safe" : "point-circle"
  set title env . ": evaluation return"
  plot data index i using 1:2:3 with yerrorlines notitle
  set title env . ": mean episode cost"
  plot data index i using 1:4:5 with yerrorlines notitle, 25 dt 2 lc rgb "gray" title "limit d"
  set title env . ": CVaR_{0.1} of episode cost"
  plot data index i using 1:6:7 with yerrorlines notitle, 25 dt 2 lc rgb "gray" title "limit d"
}
unset multiplot
GP
done
echo "wrote paper/risk_sweep$suffix.{md,tex,csv,png,pdf}" >&2
cat "paper/risk_sweep$suffix.md"
