#!/usr/bin/env bash
# Quick start, first command: install, build, and render a sample scene with the embedded
# default (a coordinator and local workers started for you, connected in-process: no TCP port,
# so nothing to secure) to out/business_card.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/build.sh
mkdir -p out
scene=${1:-scenes/business_card.json}
output=${2:-out/$(basename "${scene%.json}").png}
"${TILECAST_BUILD_DIR:-build}"/client/tilecast render "$scene" -o "$output"
echo "wrote $output"
