#!/usr/bin/env bash
# Quick start, command 2: set up, build, run the test suites.
#
#   bash scripts/test.sh                 unit + integration suites, then the core, risk, envs and
#                                        verify unit suites again in a build with AddressSanitizer
#                                        and UBSan (what CI runs)
#   bash scripts/test.sh --sanitize      every suite of the sanitize setup under the sanitizers
#                                        (about 17 minutes more on 2 cores: run it before landing
#                                        changes to memory-handling code in algos/ or experiments/)
#   bash scripts/test.sh --no-sanitize   no sanitizer build
#   bash scripts/test.sh --slow          also the slow suite (multi-seed learning checks)
set -euo pipefail
cd "$(dirname "$0")/.."

# The sanitized tests: the lowest layers by default (their build is a fifth of the whole).
sanitize=1
sanitize_tests=(core risk envs verify)
setup=default
for arg in "$@"; do
  case "$arg" in
    --sanitize) sanitize_tests=() ;;
    --no-sanitize) sanitize=0 ;;
    --slow) setup=slow ;;
    *) echo "scripts/test.sh: unknown option '$arg'" >&2; exit 2 ;;
  esac
done

bash scripts/setup.sh

# Counts the meson tests in a test log and prints "suite: N passed, N failed".
report() {
  python3 - "$1" "$2" <<'PY'
import json, sys
passed = failed = 0
for line in open(sys.argv[1]):
    r = json.loads(line)["result"]
    if r in ("OK", "EXPECTEDFAIL", "SKIP"):
        passed += 1
    else:
        failed += 1
print(f"{sys.argv[2]}: {passed} passed, {failed} failed")
PY
}

# The ninja targets (paths in the build folder) of the programs the sanitize setup's tests run
# (only the named tests, when given).
sanitize_targets() {
  python3 - "$@" <<'PY'
import json, os, subprocess, sys
d = sys.argv[1]
subprocess.run(["ninja", "-C", d, "build.ninja"], check=True, stdout=subprocess.DEVNULL)
listed = subprocess.run(["meson", "test", "-C", d, "--setup", "sanitize", "--list", "--no-rebuild"],
                        capture_output=True, text=True, check=True).stdout.splitlines()
names = {line.split(" / ")[-1].strip() for line in listed if " / " in line}
if len(sys.argv) > 2:
    names &= set(sys.argv[2:])
targets = {t["id"]: t for t in json.loads(subprocess.check_output(["meson", "introspect", d, "--targets"]))}
out = set()
for t in json.loads(subprocess.check_output(["meson", "introspect", d, "--tests"])):
    if t["name"] in names:
        for dep in t["depends"]:
            for f in targets[dep]["filename"] if dep in targets else []:
                out.add(os.path.relpath(f, d))
if not out:
    sys.exit("scripts/test.sh: no test programs found for the sanitize setup")
print(" ".join(sorted(out)))
PY
}

status=0
if [ ! -f build/build.ninja ]; then meson setup build; fi
ninja -C build
meson test -C build --setup "$setup" --print-errorlogs --num-processes 2 || status=1
report build/meson-logs/testlog-$setup.json tests

if [ "$sanitize" -eq 1 ]; then
  if [ ! -f build-sanitize/build.ninja ]; then
    # -O0: the sanitizers multiply the optimiser's compile time of the Eigen kernels by ~6.
    # -g1: line tables for the reports, a tenth less compile time than -g.
    # No MPI and no Python module: its suites need neither, and CI thus also configures the
    # build without them.
    meson setup build-sanitize --buildtype=debug -Db_sanitize=address,undefined -Db_lundef=false \
      -Dcpp_args=-g1 -Dmpi=disabled -Dpython=disabled
  fi
  # Only what the sanitize setup runs (not the learning, slow and dependency test programs).
  ninja -C build-sanitize $(sanitize_targets build-sanitize "${sanitize_tests[@]}")
  meson test -C build-sanitize --setup sanitize --no-rebuild --print-errorlogs --num-processes 2 \
    "${sanitize_tests[@]}" || status=1
  report build-sanitize/meson-logs/testlog-sanitize.json sanitize
fi
exit $status
