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
trap 'rm -f "$block"' EXIT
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
if [ "$mode" = check ]; then
  bash scripts/readme_block.sh table1 "$block" --check "bash scripts/table1_readme.sh"
else
  bash scripts/readme_block.sh table1 "$block"
fi
