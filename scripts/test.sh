#!/usr/bin/env bash
# Builds if needed and runs the whole test suite through CTest.
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS=${MAGIST3R_JOBS:-$(nproc)}
# ccache keys on paths relative to the checkout, so clones share the cache.
export CCACHE_BASEDIR="$PWD"
if [ ! -f build/build.ninja ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build build -j "$JOBS"
cd build
ctest --output-on-failure -j "$JOBS" "$@"
