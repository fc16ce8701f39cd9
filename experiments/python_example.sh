#!/usr/bin/env bash
# The README's Python section: the example (python/examples/train_and_plot.py: ppo-lag on
# cartpole-safe at d = 10 and 25, 3e5 steps, seed 1, evaluated from Python) and the binding's
# step rates (python/examples/bench_step.py), with the release build's module.
# Writes paper/python_example.{md,png} (the output, the figure, the rates), copied into the README.
#   bash experiments/python_example.sh            run (about 30 s), then copy
#   bash experiments/python_example.sh --tables   copy the stored outputs only
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" != --tables ]; then
  bash scripts/release_build.sh >/dev/null
  [ -f build-release/python/tailsafe/__init__.py ] ||
    { echo "python_example.sh: build-release has no Python module (pybind11-dev, python3-dev)" >&2; exit 1; }
  py=/usr/bin/python3  # Debian's, with numpy (the module is built for it)
  out=runs/python_example
  rm -rf "$out"
  {
    echo '```'
    echo "\$ PYTHONPATH=build-release/python python3 python/examples/train_and_plot.py --out $out"
    PYTHONPATH=build-release/python "$py" python/examples/train_and_plot.py --out "$out" |
      sed -E 's#(runs/python_example/[a-z-]+__ppo-lag__s1)__[0-9TZ]+#\1__<UTC>#'
    echo '```'
    echo
    echo '![learning curves from Python](paper/python_example.png)'
    echo
    echo "Steps per second through the binding (\`python3 python/examples/bench_step.py\`, release"
    echo "build, zero actions, this machine):"
    echo
    PYTHONPATH=build-release/python "$py" python/examples/bench_step.py
  } > paper/python_example.md
  cp "$out/curves.png" paper/python_example.png
fi
bash scripts/readme_block.sh python_example paper/python_example.md
cat paper/python_example.md
