#!/usr/bin/env bash
# Installs what valverl needs from Debian's packages (idempotent), then configures and
# builds it. Usage: ./setup.sh [BUILD_DIR]   (default: build)
set -euo pipefail
cd "$(dirname "$0")"
BUILD_DIR=${1:-build}

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libtorch-dev libeigen3-dev libyaml-cpp-dev libcxxopts-dev libhdf5-dev
  libgtest-dev libgmock-dev libbenchmark-dev nlohmann-json3-dev libfmt-dev
  # LibTorch calls whatever libblas.so.3 is selected; the reference BLAS is ~5x slower.
  libopenblas0-pthread
  # Plotting and the Python peer benchmark run on Debian's interpreter.
  python3 python3-numpy python3-matplotlib python3-h5py python3-yaml python3-torch
  # The Python module (pybind11), its pip install (offline) and tests: runs read into pandas.
  pybind11-dev python3-pybind11 python3-dev python3-pandas python3-pip python3-setuptools python3-wheel
  # valverl tune-hp drives its training runs through Optuna (TPE, median pruner, SQLite).
  python3-optuna
  # Firmware and firmware-in-the-loop.
  gcc-avr avr-libc binutils-avr libsimavr-dev simavr libelf-dev
  # Sweeps across MPI ranks.
  libopenmpi-dev openmpi-bin
  # The valve fit's optimiser (valverl fit).
  libnlopt-cxx-dev
  # Decoder fuzzing (libFuzzer, ASan, UBSan); the format check CI runs.
  clang libclang-rt-dev clang-format
  # The native kernels cross-built for AArch64 and run under qemu (tests/agents/test_aarch64_fast.cpp).
  g++-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build "$BUILD_DIR" -j "$(nproc)"
