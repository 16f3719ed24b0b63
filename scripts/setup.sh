#!/usr/bin/env bash
# Sets up APPL on a fresh Debian 12 machine: installs every Debian package the project
# needs (apt-get update first) and builds it in Release into ./build.
#   scripts/setup.sh            install what is missing, configure, build
#   APPL_BUILD_DIR=dir          build somewhere else (default: build)
#   APPL_SKIP_APT=1             do not touch packages (e.g. no root, already installed)
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libmujoco-dev libqhull-dev          # MuJoCo 2.2.2 (its CMake config names qhull's headers)
  libeigen3-dev nlohmann-json3-dev libhdf5-dev libpng-dev libssl-dev
  libvalijson-dev                     # JSON Schema validation of the design session's tool calls
  libcurl4-openssl-dev                # the LLM designer's Chat Completions client (HTTP/HTTPS)
  libegl-dev libopengl-dev libegl1 libegl-mesa0 libgl1-mesa-dri   # headless EGL rendering
  libtorch-dev libopenblas0-openmp    # LibTorch 1.13; OpenBLAS (not netlib) behind its Linear layers
  libdnnl-dev                         # oneDNN 2.6 headers: the blocked sampling pass calls it directly
  libgtest-dev libgmock-dev libbenchmark-dev
  python3 python3-h5py python3-numpy  # the robomimic-style reader used by the tests
)

if [[ "${APPL_SKIP_APT:-0}" != "1" ]]; then
  missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if ((${#missing[@]})); then
    SUDO=""
    [[ "$(id -u)" -ne 0 ]] && SUDO="sudo"
    echo "setup: installing ${#missing[@]} Debian package(s): ${missing[*]}"
    $SUDO apt-get update -q
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${PACKAGES[@]}"
  else
    echo "setup: all ${#PACKAGES[@]} Debian packages present"
  fi
fi

BUILD_DIR="${APPL_BUILD_DIR:-build}"
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$BUILD_DIR"
echo "setup: built $BUILD_DIR/apps/appl/appl"
