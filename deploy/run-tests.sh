#!/usr/bin/env bash
# Quick start, second command (and what CI runs): install, build, run the whole test suite.
# Slow tiers carry ctest labels (integration, numerics, containers, ...) and run here too.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/build.sh
build_dir=${TILECAST_BUILD_DIR:-build}
ctest --test-dir "$build_dir" --output-on-failure -j "$(nproc)" --timeout 900 "$@"
