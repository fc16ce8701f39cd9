#!/usr/bin/env bash
# The tree stays formatted: every C++ file under the source folders against the committed
# .clang-format. Run by `meson test` (suite format); fix with
#   find core risk envs shields algos experiments python tests -name '*.h' -o -name '*.cpp' | xargs clang-format -i
set -euo pipefail
cd "${1:-$(dirname "$0")/..}"
if ! command -v clang-format >/dev/null; then
  echo "check_format.sh: clang-format is not installed (bash scripts/setup.sh installs it)" >&2
  exit 1
fi
bad=()
while IFS= read -r -d '' f; do
  clang-format --dry-run --Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done < <(find core risk envs shields algos experiments python tests \( -name '*.h' -o -name '*.cpp' \) -print0 | sort -z)
if [ ${#bad[@]} -gt 0 ]; then
  echo "check_format.sh: ${#bad[@]} file(s) not formatted with .clang-format:" >&2
  printf '  %s\n' "${bad[@]}" >&2
  exit 1
fi
echo "check_format.sh: all files formatted"
