#!/usr/bin/env bash
# The experiment scripts' release binary: Debian packages (scripts/setup.sh), then build-release
# (release, tests off) configured if needed and brought up to date; prints the binary's path.
#   tailsafe=$(bash scripts/release_build.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh >&2
[ -f build-release/build.ninja ] || meson setup build-release --buildtype=release -Dtests=false >&2
ninja -C build-release >/dev/null
echo build-release/experiments/tailsafe
