#!/usr/bin/env bash
# The README's Table 1 and ablation tables, copied from the files experiments/reproduce_table1.sh
# writes (paper/table1_<task>.md, paper/ablation_<task>.md), between the lines
# <!-- table1:begin --> and <!-- table1:end -->, so the README never shows other numbers.
#   bash scripts/table1_readme.sh           rewrite README.md
#   bash scripts/table1_readme.sh --check   exit 1 if README.md differs (meson test table1-doc)
set -euo pipefail
cd "$(dirname "$0")/.."
mode=write
[ "${1:-}" = "--check" ] && mode=check
block=$(mktemp)
trap 'rm -f "$block" "$block.readme"' EXIT
first=1
for task in cartpole:cartpole-safe point:point-circle cheetah:half-cheetah-safe drone:drone-landing; do
  short=${task%%:*} name=${task#*:}
  for f in "paper/table1_$short.md" "paper/ablation_$short.md"; do
    [ -f "$f" ] || { echo "table1_readme.sh: $f is missing (bash experiments/reproduce_table1.sh)" >&2; exit 1; }
  done
  {
    [ "$first" -eq 1 ] || echo
    first=0
    echo "$name (\`paper/table1_$short.md\`, \`paper/ablation_$short.md\`):"
    echo
    cat "paper/table1_$short.md"
    echo
    cat "paper/ablation_$short.md"
  } >> "$block"
done
grep -q '^<!-- table1:begin -->$' README.md && grep -q '^<!-- table1:end -->$' README.md ||
  { echo "table1_readme.sh: README.md has no <!-- table1:begin/end --> lines" >&2; exit 1; }
awk -v block="$block" '
  /^<!-- table1:begin -->$/ { print; while ((getline line < block) > 0) print line; skip = 1; next }
  /^<!-- table1:end -->$/ { skip = 0 }
  !skip { print }' README.md > "$block.readme"
if [ "$mode" = check ]; then
  if ! cmp -s README.md "$block.readme"; then
    echo "table1_readme.sh: README.md's Table 1 differs from paper/table1_*.md, ablation_*.md; run" >&2
    echo "  bash scripts/table1_readme.sh" >&2
    diff README.md "$block.readme" | head -20 >&2 || true
    exit 1
  fi
  echo "table1_readme.sh: README.md's Table 1 matches paper/"
else
  cp "$block.readme" README.md
fi
