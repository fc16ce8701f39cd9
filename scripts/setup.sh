#!/usr/bin/env bash
# Installs the Debian 12 packages tailsafe builds and runs with, only those that are missing:
# apt runs only when something is missing, so a second call is a no-op.
set -euo pipefail

packages=(
  g++ meson ninja-build pkg-config ccache python3
  libeigen3-dev libode-dev libceres-dev libgoogle-glog-dev libgflags-dev
  libnlopt-cxx-dev libboost-dev libboost-program-options-dev
  libgtest-dev gnuplot-nox clang-format nlohmann-json3-dev
  # Optional in the build (Meson options mpi and python), wanted by the tests:
  libopenmpi-dev openmpi-bin pybind11-dev python3-dev python3-numpy
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "tailsafe setup: installing ${missing[*]}"
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null
fi
