#!/usr/bin/env bash
# Where a PPO run's time goes: `perf record` of tailsafe at RLtools' Pendulum settings
# (experiments/configs/pendulum-rltools.ini, seed 1, one thread, the final evaluation cut to one
# episode), grouped into kernels, as shares of the samples, beside the stored profile of the same
# script at commit 6af9e28 (Eigen's GEMM: paper/profile_ppo_eigen.md). perf is Debian's
# linux-perf. Writes paper/profile_ppo.md, copied into the README.
#   bash experiments/profile_ppo.sh            profile (about 10 s), then copy
#   bash experiments/profile_ppo.sh --tables   copy the stored table only
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" != --tables ]; then
  command -v perf >/dev/null || { echo "profile_ppo.sh: perf is not installed (linux-perf)" >&2; exit 1; }
  tailsafe=${TAILSAFE:-$(bash scripts/release_build.sh)}
  work=runs/profile_ppo
  rm -rf "$work"
  mkdir -p "$work"
  perf record -q -o "$work/perf.data" -F 4999 "$tailsafe" train \
    --config experiments/configs/pendulum-rltools.ini --seed 1 --quiet --run-dir "$work/run" \
    --set eval.episodes=1 > /dev/null 2>&1
  perf report -i "$work/perf.data" --no-children --sort symbol --stdio 2>/dev/null |
    grep -E '^ +[0-9.]+%' > "$work/symbols.txt"
  python3 - "$work/symbols.txt" "$work/run/summary.json" paper/profile_ppo_eigen.md \
    > paper/profile_ppo.md <<'PY'
import json, re, sys
groups = [  # (kernel, pattern of the symbol)
    ("GEMM kernel (core/gemm, with its epilogues)", r"GemmF32|CachedBlocking|EigenBlocking"),
    ("GEMM micro-kernel (Eigen gebp)", r"gebp_kernel"),
    ("GEMM packing (Eigen gemm_pack_lhs/rhs)", r"gemm_pack_(lhs|rhs)"),
    ("GEMM driver and blocking heuristics", r"general_matrix_matrix_product|evaluateProductBlockingSizes|generic_product_impl"),
    ("matrix-vector products (Eigen gemv)", r"general_matrix_vector_product|gemv_dense_selector"),
    ("Mlp::Forward (activations, bias)", r"Mlp<float>::Forward"),
    ("Mlp::Backward (activation derivatives, bias sums)", r"Mlp<float>::Backward|MultiplyByDerivative"),
    ("Adam step", r"Adam<float>::Step"),
    ("memset (zeroing buffers)", r"memset"),
    ("minibatch gather", r"Gather"),
    ("environment (Pendulum step, sin/cos)", r"Pendulum|Env::Step|__sin|__cos|__sincos"),
    ("policy sampling and log-probabilities", r"Rng::|GaussianPolicy|LogProb|Sample"),
    ("rollout collection and GAE", r"Collect|Gae|Advantage|Rollout"),
]
shares = {g: 0.0 for g, _ in groups}
other = 0.0
for line in open(sys.argv[1]):
    m = re.match(r"\s+([0-9.]+)%\s+\[[.k]\]\s+(.*)", line)
    if not m:
        continue
    share, sym = float(m.group(1)), m.group(2)
    for g, pat in groups:
        if re.search(pat, sym):
            shares[g] += share
            break
    else:
        other += share
s = json.load(open(sys.argv[2]))
# The stored profile of the same script at commit 6af9e28 (Eigen's GEMM), as the first column.
before, before_s = {}, "?"
for line in open(sys.argv[3]):
    m = re.match(r"\| (.+) \| ([0-9.]+)% \|$", line.strip())
    if m:
        before[m.group(1)] = float(m.group(2))
    m = re.search(r"steps in ([0-9.]+) s under perf", line)
    if m:
        before_s = m.group(1)
print("| kernel | share, Eigen's GEMM (6af9e28) | share, now |")
print("|---|---:|---:|")
for g, _ in groups:
    print(f"| {g} | {before.get(g, 0.0):.1f}% | {shares[g]:.1f}% |")
print(f"| everything else | {before.get('everything else', 0.0):.1f}% | {other:.1f}% |")
print()
print(f"(the profiled run now: {s['steps']:,} steps in {s['wall_s']:.2f} s under perf, return "
      f"{s['return_mean']:.1f} on its one evaluation episode; at 6af9e28 {before_s} s)")
PY
fi
bash scripts/readme_block.sh profile_ppo paper/profile_ppo.md
cat paper/profile_ppo.md
