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
trap 'rm -f "$tables" "$tables.readme"' EXIT
"$bin" list options --markdown > "$tables"
awk -v tables="$tables" '
  /^<!-- options:begin -->$/ { print; while ((getline line < tables) > 0) print line; skip = 1; next }
  /^<!-- options:end -->$/ { skip = 0 }
  !skip { print }' README.md > "$tables.readme"
if [ "$mode" = check ]; then
  if ! cmp -s README.md "$tables.readme"; then
    echo "option_tables.sh: README.md's option tables differ from the declarations; run" >&2
    echo "  bash scripts/option_tables.sh" >&2
    diff README.md "$tables.readme" | head -20 >&2 || true
    exit 1
  fi
  echo "option_tables.sh: README.md's option tables match the declarations"
else
  cp "$tables.readme" README.md
fi
