#!/usr/bin/env bash
# The train/* benchmarks of two commits side by side on this machine: builds COMMIT's release
# binary in a temporary worktree (tests, MPI and Python off), then runs `tailsafe bench --filter
# FILTER` of it and of the current tree's build-release alternately, N times each, and prints the
# medians and their ratio as a Markdown table.
#   bash experiments/bench_ab.sh COMMIT [N=3] [FILTER=train/]
set -euo pipefail
cd "$(dirname "$0")/.."
commit=${1:?usage: bash experiments/bench_ab.sh COMMIT [N] [FILTER]}
n=${2:-3}
filter=${3:-train/}
new=$(bash scripts/release_build.sh)
tree=$(mktemp -d)
trap 'git worktree remove --force "$tree" >/dev/null 2>&1 || true; rm -f "$out"' EXIT
out=$(mktemp)
git worktree add --detach -f "$tree" "$commit" >/dev/null
(cd "$tree" && meson setup build-release --buildtype=release -Dtests=false -Dpython=disabled \
  -Dmpi=disabled >/dev/null && ninja -C build-release >/dev/null)
old=$tree/build-release/experiments/tailsafe
for _ in $(seq "$n"); do
  "$old" bench --filter "$filter" | awk '/ /{print "old", $1, $2}' | grep -v "^old name" >> "$out"
  "$new" bench --filter "$filter" | awk '/ /{print "new", $1, $2}' | grep -v "^new name" >> "$out"
done
python3 - "$out" "$commit" "$n" <<'PY'
import collections, statistics, sys
d = collections.defaultdict(list)
for line in open(sys.argv[1]):
    b, name, value = line.split()
    d[(name, b)].append(float(value))
print(f"| benchmark | {sys.argv[2][:7]} | this tree | ratio |")
print("|---|---:|---:|---:|")
for name in sorted({k for k, _ in d}):
    o, w = statistics.median(d[(name, "old")]), statistics.median(d[(name, "new")])
    print(f"| `{name}` | {o:.4g} | {w:.4g} | {w / o:.3f} |")
print(f"\nMedians of {sys.argv[3]} alternating runs each.")
PY
