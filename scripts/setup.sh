#!/usr/bin/env bash
# Sets magist3r up on a fresh Debian 12 machine: installs the Debian packages,
# configures and builds a Release build in build/, then runs the main job on
# its built-in default (MAGIST3R_SKIP_DEMO=1 skips that last step).
# Idempotent: a second run only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libeigen3-dev libceres-dev libopencv-dev libopen3d-dev libnanoflann-dev libembree-dev
  nlohmann-json3-dev libcli11-dev libgtest-dev libgmock-dev libbenchmark-dev
  libtorch-dev libopenblas0-pthread libgloo-dev
  libgrpc++-dev protobuf-compiler-grpc protobuf-compiler libprotobuf-dev libsqlite3-dev openssl
  libcpp-httplib-dev libjs-three chromium assimp-utils
  clang libclang-rt-14-dev
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
fi

# OpenBLAS as the BLAS alternative (about 3x faster than the reference BLAS here).
if [ -e /usr/lib/x86_64-linux-gnu/openblas-pthread/libblas.so.3 ] && command -v update-alternatives >/dev/null; then
  update-alternatives --set libblas.so.3-x86_64-linux-gnu \
    /usr/lib/x86_64-linux-gnu/openblas-pthread/libblas.so.3 >/dev/null 2>&1 || true
fi

JOBS=${MAGIST3R_JOBS:-$(nproc)}
# ccache keys on paths relative to the checkout, so clones share the cache.
export CCACHE_BASEDIR="$PWD"
if [ ! -f build/build.ninja ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build build -j "$JOBS"

if [ "${MAGIST3R_SKIP_DEMO:-0}" != "1" ]; then
  ./build/magist3r demo --out out/demo
fi
