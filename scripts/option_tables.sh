#!/usr/bin/env bash
# The README's option tables, generated from the options' declarations (Fields()) by
# `tailsafe list options --markdown`, between the lines <!-- options:begin --> and
# <!-- options:end -->.
#   bash scripts/option_tables.sh                 rewrite README.md
#   bash scripts/option_tables.sh --check BIN     exit 1 if README.md differs (meson test options-doc)
# BIN defaults to build-release/experiments/tailsafe.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=write
if [ "${1:-}" = "--check" ]; then mode=check; shift; fi
bin=${1:-build-release/experiments/tailsafe}
tables=$(mktemp)
trap 'rm -f "$tables"' EXIT
"$bin" list options --markdown > "$tables"
if [ "$mode" = check ]; then
  bash scripts/readme_block.sh options "$tables" --check "bash scripts/option_tables.sh"
else
  bash scripts/readme_block.sh options "$tables"
fi
