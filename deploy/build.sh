#!/usr/bin/env bash
# Installs what is missing, then configures and builds tilecast into ./build (or $TILECAST_BUILD_DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
build_dir=${TILECAST_BUILD_DIR:-build}
launcher=()
if command -v ccache >/dev/null; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  # Paths relative to the source tree, and one locale (ccache hashes it): the same sources
  # compiled in another checkout, or in deploy/Dockerfile's build stage (/src), hit the cache.
  export CCACHE_BASEDIR=$PWD CCACHE_NOHASHDIR=1 LANG=C.UTF-8
  unset LC_ALL LC_CTYPE LC_MESSAGES
fi
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE="${TILECAST_BUILD_TYPE:-RelWithDebInfo}" \
  "${launcher[@]}" "$@"
cmake --build "$build_dir" -j "$(nproc)"
