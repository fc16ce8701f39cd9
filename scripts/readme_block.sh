#!/usr/bin/env bash
# Replaces the lines of README.md between <!-- NAME:begin --> and <!-- NAME:end --> with FILE,
# or with --check exits 1 (showing the difference) if they differ from it.
#   bash scripts/readme_block.sh NAME FILE [--check] [HINT]
# HINT: the command that regenerates the block, printed when the check fails.
set -euo pipefail
cd "$(dirname "$0")/.."
name=$1 file=$2 mode=${3:-write} hint=${4:-}
grep -q "^<!-- $name:begin -->\$" README.md && grep -q "^<!-- $name:end -->\$" README.md ||
  { echo "readme_block.sh: README.md has no <!-- $name:begin/end --> lines" >&2; exit 1; }
out=$(mktemp)
trap 'rm -f "$out"' EXIT
awk -v block="$file" -v begin="<!-- $name:begin -->" -v end="<!-- $name:end -->" '
  $0 == begin { print; while ((getline line < block) > 0) print line; skip = 1; next }
  $0 == end { skip = 0 }
  !skip { print }' README.md > "$out"
if [ "$mode" = --check ]; then
  if ! cmp -s README.md "$out"; then
    echo "readme_block.sh: README.md's $name block is stale; run" >&2
    echo "  $hint" >&2
    diff README.md "$out" | head -20 >&2 || true
    exit 1
  fi
  echo "readme_block.sh: README.md's $name block is current"
else
  cp "$out" README.md
fi
