#!/usr/bin/env bash
# half-cheetah-safe's env step (ODE; both formulations, envs/half_cheetah.h) beside MuJoCo's
# HalfCheetah (Gymnasium's half_cheetah.xml, frame_skip 5: one env step is 6 random controls and
# 5 mj_step calls, reset every 1000 steps), one thread each on core 1, three alternating runs:
# env steps per second, medians.
# MuJoCo is not a Debian package: MUJOCO points at a build or release with include/mujoco/ and
# lib/libmujoco.so (this machine's: google-deepmind/mujoco 3.12.1, built with clang 14 Release
# -march=native and its pinned dependencies from local copies, FETCHCONTENT_FULLY_DISCONNECTED;
# GCC 12 with MuJoCo's default LTO and lld gives an empty library); HALF_CHEETAH_XML is
# Farama-Foundation/Gymnasium's gymnasium/envs/mujoco/assets/half_cheetah.xml.
# Writes paper/mujoco_half_cheetah.md, copied into the README.
#   MUJOCO=<dir> HALF_CHEETAH_XML=<file> bash experiments/mujoco_half_cheetah.sh   (about 1 min)
#   bash experiments/mujoco_half_cheetah.sh --tables   copy the stored table only
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = --tables ]; then
  bash scripts/readme_block.sh mujoco_half_cheetah paper/mujoco_half_cheetah.md
  exit 0
fi
: "${MUJOCO:?set MUJOCO to a MuJoCo build or release (include/, lib/libmujoco.so)}"
: "${HALF_CHEETAH_XML:?set HALF_CHEETAH_XML to the half_cheetah.xml of Gymnasium}"
tailsafe=${TAILSAFE:-$(bash scripts/release_build.sh)}
work=runs/mujoco_half_cheetah
rm -rf "$work"
mkdir -p "$work"
cc=$(command -v clang || command -v gcc)
"$cc" -O2 -march=native -Wall -o "$work/half_cheetah_bench" experiments/mujoco/half_cheetah_bench.c \
  -I"$MUJOCO/include" -L"$MUJOCO/lib" -lmujoco -Wl,-rpath,"$MUJOCO/lib"
for run in 1 2 3; do
  taskset -c 1 "$work/half_cheetah_bench" "$HALF_CHEETAH_XML" 200000 20000 0 "$run" >> "$work/mujoco.log"
  taskset -c 1 "$tailsafe" bench --json --filter env_step/half-cheetah-safe >> "$work/tailsafe.jsonl"
  taskset -c 1 "$tailsafe" bench --json --filter env_step_planar/half-cheetah-safe \
    >> "$work/tailsafe_planar.jsonl"
done
python3 - "$work" > paper/mujoco_half_cheetah.md <<'PY'
import json, re, statistics, sys
work = sys.argv[1]
log = open(f"{work}/mujoco.log").read()
mj = [float(x) for x in re.findall(r"env_steps/s=([0-9.]+)", log)]
version = re.search(r"MuJoCo (\S+)", log).group(1)
m = statistics.median(mj)
print("| one thread, env steps/s (3 runs, median) | runs | median | / MuJoCo |")
print("|---|---|---:|---:|")
print(f"| MuJoCo {version}, HalfCheetah, frame_skip 5 | {', '.join(f'{x:,.0f}' for x in mj)} | {m:,.0f} | 1.00x |")
for file, name in (("tailsafe", "tailsafe half-cheetah-safe (ODE joints, the default)"),
                   ("tailsafe_planar", "tailsafe half-cheetah-safe, `env.planar_joints=true`")):
    ts = [json.loads(l)["value"] for l in open(f"{work}/{file}.jsonl")]
    t = statistics.median(ts)
    print(f"| {name} | {', '.join(f'{x:,.0f}' for x in ts)} | {t:,.0f} | {t / m:.2f}x |")
PY
bash scripts/readme_block.sh mujoco_half_cheetah paper/mujoco_half_cheetah.md
cat paper/mujoco_half_cheetah.md
