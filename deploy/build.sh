#!/usr/bin/env bash
# Installs what is missing, then configures and builds tilecast into ./build (or $TILECAST_BUILD_DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
build_dir=${TILECAST_BUILD_DIR:-build}
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE="${TILECAST_BUILD_TYPE:-RelWithDebInfo}" \
  "$@"
cmake --build "$build_dir" -j "$(nproc)"
