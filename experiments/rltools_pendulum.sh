#!/usr/bin/env bash
# PPO and SAC on Pendulum, tailsafe beside RLtools (rl-tools/rl-tools, JMLR 2024) at RLtools'
# settings, 10 seeds each, on one core: training time (the loop alone, evaluation excluded) and
# the final deterministic return over 1000 episodes. RLtools is built from a checkout given in RLTOOLS
# (git clone https://github.com/rl-tools/rl-tools) with g++ -O3 -march=native, once generic and
# once with single-threaded OpenBLAS (libopenblas-serial-dev); its training.cpp is copied with
# three edits: the nn BLAS dispatch header included (without it the OpenBLAS build never calls
# BLAS), a timer around the training loop, and the seeds taken from the command line.
# SAC's training.h likewise gets the seed (RLtools fixes it at 0) and the timer; its time comes
# from the BENCHMARK build (no evaluation), its return from the build with RLtools' evaluation
# step set to 1000 episodes at the end (the evaluation has its own random stream).
# tailsafe: experiments/configs/pendulum-rltools{,-sac}.ini; for PPO also the same with its default
# networks (tanh, orthogonal init, tanh-squashed mean, observation normalisation, gradient clip
# 0.5), and each of those defaults alone put back.
# Writes paper/rltools_pendulum.md, copied into the README.
#   RLTOOLS=/path/to/rl-tools bash experiments/rltools_pendulum.sh   (about 3 minutes)
#   bash experiments/rltools_pendulum.sh --tables                     copy the stored table only
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" != --tables ]; then
  : "${RLTOOLS:?set RLTOOLS to a checkout of rl-tools/rl-tools}"
  tailsafe=${TAILSAFE:-$(bash scripts/release_build.sh)}
  work=runs/rltools_pendulum
  rm -rf "$work"
  mkdir -p "$work"
  src="$work/bench.cpp"
  cp "$RLTOOLS/src/rl/environments/pendulum/ppo/cpu/training.cpp" "$src"
  cp "$RLTOOLS/src/rl/environments/pendulum/ppo/cpu/config.h" "$work/config.h"
  sac="$work/sac_bench.h"
  cp "$RLTOOLS/src/rl/environments/pendulum/sac/cpu/training.h" "$sac"
  python3 - "$src" "$sac" <<'PY'
import sys
ppo, sac = sys.argv[1], sys.argv[2]
text = {p: open(p).read() for p in (ppo, sac)}
def edit(p, old, new):
    if text[p].count(old) != 1:
        sys.exit(f"rltools_pendulum.sh: RLtools' {p} changed: cannot find {old!r}")
    text[p] = text[p].replace(old, new)
timer = ("std::cout << \"train_s \" << std::chrono::duration<double>("
         "std::chrono::steady_clock::now() - t0).count() << std::endl;\n")
edit(ppo, "#include <rl_tools/nn/optimizers/adam/operations_generic.h>\n",
     "#include <rl_tools/nn/optimizers/adam/operations_generic.h>\n"
     "#include <rl_tools/nn/operations_cpu_mux.h>\n#include <chrono>\n")
edit(ppo, "    while(!rlt::step(device, ts)){\n    }\n",
     "    const auto t0 = std::chrono::steady_clock::now();\n"
     "    while(!rlt::step(device, ts)){\n    }\n    " + timer)
edit(ppo, "    for (TI seed=0; seed < 1; seed++){",
     "    const TI first = std::atoi(argv[1]), count = std::atoi(argv[2]);\n"
     "    verbose = false;\n    for (TI seed=first; seed < first + count; seed++){")
edit(sac, "    rlt::init(device, ts, 0);\n",
     "    rlt::init(device, ts, seed);\n    const auto t0 = std::chrono::steady_clock::now();\n")
edit(sac, "    rlt::free(device, device.logger);\n    rlt::free(device, ts);",
     "    " + timer + "    rlt::free(device, device.logger);\n    rlt::free(device, ts);")
edit(sac, "    static constexpr TI EVALUATION_EPISODES = 100;",
     "    static constexpr TI NUM_EVALUATION_EPISODES = 1000;\n"
     "    static constexpr TI EVALUATION_INTERVAL = 10000;\n"
     "    static constexpr TI N_EVALUATIONS = 2;")
text[sac] = "#include <chrono>\n" + text[sac]
for p, t in text.items():
    open(p, "w").write(t)
PY
  base=(-std=c++17 -O3 -march=native -I"$RLTOOLS/include" -DRL_TOOLS_DISABLE_TENSORBOARD)
  flags=("${base[@]}" -DBENCHMARK)
  blas=(-DRL_TOOLS_BACKEND_ENABLE_OPENBLAS -I/usr/include/x86_64-linux-gnu/openblas-serial
        -L/usr/lib/x86_64-linux-gnu/openblas-serial -Wl,-rpath,/usr/lib/x86_64-linux-gnu/openblas-serial)
  echo "rltools_pendulum: building RLtools" >&2
  g++ "${flags[@]}" "$src" -o "$work/rltools_generic"
  g++ "${flags[@]}" "${blas[@]}" "$src" -o "$work/rltools_openblas" -lopenblas
  printf '#include "sac_bench.h"\n#include <cstdlib>\nint main(int argc, char** argv) {\n  for (int s = std::atoi(argv[1]); s < std::atoi(argv[1]) + std::atoi(argv[2]); ++s) run(s);\n}\n' \
    > "$work/sac_bench.cpp"
  g++ "${flags[@]}" "${blas[@]}" "$work/sac_bench.cpp" -o "$work/rltools_sac_time" -lopenblas
  g++ "${base[@]}" "${blas[@]}" "$work/sac_bench.cpp" -o "$work/rltools_sac_eval" -lopenblas
  for b in openblas generic; do
    echo "rltools_pendulum: RLtools PPO ($b), seeds 1-10" >&2
    "$work/rltools_$b" 1 10 > "$work/rltools_$b.log" 2>&1
  done
  echo "rltools_pendulum: RLtools SAC (OpenBLAS), seeds 1-10" >&2
  "$work/rltools_sac_time" 1 10 > "$work/rltools_sac_time.log" 2>&1
  (cd "$work" && ./rltools_sac_eval 1 10 > rltools_sac_eval.log 2>&1)
  run() {  # run NAME CONFIG [--set ...]: tailsafe, seeds 1-10
    local name=$1 config=$2
    shift 2
    echo "rltools_pendulum: tailsafe ($name), seeds 1-10" >&2
    for s in 1 2 3 4 5 6 7 8 9 10; do
      "$tailsafe" train --config "experiments/configs/$config.ini" --seed "$s" --quiet \
        --run-dir "$work/$name/s$s" "$@" > /dev/null
    done
  }
  run sac pendulum-rltools-sac
  run rltools_settings pendulum-rltools
  run tailsafe_networks pendulum-rltools --set algo.activation=tanh algo.critic_activation=tanh \
    algo.init=orthogonal algo.tanh_mean=true algo.normalize_obs=true algo.max_grad_norm=0.5
  run with_tanh pendulum-rltools --set algo.activation=tanh algo.critic_activation=tanh
  run with_orthogonal pendulum-rltools --set algo.init=orthogonal
  run with_tanh_mean pendulum-rltools --set algo.tanh_mean=true
  run with_obs_norm pendulum-rltools --set algo.normalize_obs=true
  run with_grad_clip pendulum-rltools --set algo.max_grad_norm=0.5
  python3 - "$work" > paper/rltools_pendulum.md <<'PY'
import glob, json, os, re, statistics, sys
work = sys.argv[1]
def row(name, train, ret):
    m = statistics.median
    return (f"| {name} | {m(train):.3f} ({min(train):.3f}-{max(train):.3f}) | "
            f"{m(ret):.1f} | {min(ret):.1f} ... {max(ret):.1f} |")
print("| PPO on Pendulum, RLtools' settings, 10 seeds, one core | training s, median (range) "
      "| final return, median | min ... max |")
print("|---|---:|---:|---:|")
for b, label in (("openblas", "RLtools + OpenBLAS (serial)"), ("generic", "RLtools, generic")):
    t = open(os.path.join(work, f"rltools_{b}.log")).read()
    print(row(label, [float(x) for x in re.findall(r"train_s ([0-9.e+-]+)", t)],
              [float(x) for x in re.findall(r"Final return: ([0-9.e+-]+)", t)]))
labels = [("rltools_settings", "tailsafe, `pendulum-rltools.ini`"),
          ("tailsafe_networks", "tailsafe, its default networks (all five below)"),
          ("with_tanh", "... with tanh hidden layers"),
          ("with_orthogonal", "... with orthogonal init"),
          ("with_tanh_mean", "... with the tanh-squashed mean"),
          ("with_obs_norm", "... with observation normalisation"),
          ("with_grad_clip", "... with gradient clip 0.5")]
def ours(name):
    s = [json.load(open(f)) for f in glob.glob(os.path.join(work, name, "s*", "summary.json"))]
    return [x["wall_s"] for x in s], [x["return_mean"] for x in s]
for name, label in labels:
    print(row(label, *ours(name)))
print()
print("| SAC on Pendulum, RLtools' settings, 10 seeds, one core | training s, median (range) "
      "| final return, median | min ... max |")
print("|---|---:|---:|---:|")
t = open(os.path.join(work, "rltools_sac_time.log")).read()
e = open(os.path.join(work, "rltools_sac_eval.log")).read()
print(row("RLtools + OpenBLAS (serial)", [float(x) for x in re.findall(r"train_s ([0-9.e+-]+)", t)],
          [float(x) for x in re.findall(r"Step: 10000/10000 Mean return: ([0-9.e+-]+)", e)]))
print(row("tailsafe, `pendulum-rltools-sac.ini`", *ours("sac")))
PY
fi
bash scripts/readme_block.sh rltools_pendulum paper/rltools_pendulum.md
cat paper/rltools_pendulum.md
