#!/usr/bin/env bash
# Quick start, second command (and what CI runs): install, build, run the whole test suite.
# Slow tiers carry ctest labels (integration, numerics, containers, ...) and run here too.
# Then, by default, two sanitizer tiers (TILECAST_WITH_ASAN=0 / TILECAST_WITH_TSAN=0 skip them for
# a quick local run; CI always runs both):
# - ASan/UBSan: a clang build in build-asan (TILECAST_ASAN=ON) that runs every libFuzzer target of
#   tests/fuzz for TILECAST_FUZZ_SECONDS with its seed corpus and kept regressions (label fuzz),
#   and the core, service and web_logic labels under AddressSanitizer and UndefinedBehaviorSanitizer
#   (docs/testing.md; why not scene there).
# - ThreadSanitizer: a clang build in build-tsan (-fsanitize=thread, and -Wthread-safety as an
#   error) running the integration, service and faults labels, all but the soak and six corners of
#   one matrix (docs/architecture.md, "What the ThreadSanitizer tier can and cannot see").
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/build.sh
build_dir=${TILECAST_BUILD_DIR:-build}
ctest --test-dir "$build_dir" --output-on-failure -j "$(nproc)" --timeout 900 "$@"

launcher=()
if command -v ccache >/dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi

if [[ "${TILECAST_WITH_ASAN:-1}" == 1 ]]; then
  asan_dir=${TILECAST_ASAN_BUILD_DIR:-build-asan}
  start=$(date +%s)
  CC=clang CXX=clang++ cmake -S . -B "$asan_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DTILECAST_ASAN=ON -DTILECAST_BUILD_BENCH=OFF \
    -DTILECAST_FUZZ_SECONDS="${TILECAST_FUZZ_SECONDS:-20}" "${launcher[@]}"
  # Only what the fuzz, core, service and soak labels run (the soak: 10,000 jobs through real
  # coordinator and worker processes, which LeakSanitizer checks when they exit).
  cmake --build "$asan_dir" -j "$(nproc)" --target tilecast_fuzzers core_tests \
    tilecast_service_tests tilecast_coordinator_tests tilecast_client_retry_tests \
    tilecast_client_ride_tests tilecast_faults_limits_test tilecast_web_tests
  # Any report fails the test that hit it. tests/lsan.supp names Debian libraries only (assimp's
  # own leaks on malformed files); nothing in tilecast is suppressed.
  export ASAN_OPTIONS="detect_leaks=1 abort_on_error=1 strict_string_checks=1"
  export LSAN_OPTIONS="suppressions=$PWD/tests/lsan.supp"
  export UBSAN_OPTIONS="print_stacktrace=1 halt_on_error=1"
  ctest --test-dir "$asan_dir" --output-on-failure -j "$(nproc)" --timeout 900 \
    -L '^(fuzz|core|service|soak|web_logic)$'
  echo "run-tests: ASan/UBSan tier took $(($(date +%s) - start)) s (build + fuzz + tests)"
fi

if [[ "${TILECAST_WITH_TSAN:-1}" == 0 ]]; then
  exit 0
fi
tsan_dir=${TILECAST_TSAN_BUILD_DIR:-build-tsan}
start=$(date +%s)
CC=clang CXX=clang++ cmake -S . -B "$tsan_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DTILECAST_TSAN=ON -DTILECAST_BUILD_BENCH=OFF "${launcher[@]}"
# Only what the integration, service and faults labels run (the binaries those tests start).
cmake --build "$tsan_dir" -j "$(nproc)" --target tilecast_integration_tests \
  tilecast_service_tests tilecast_coordinator_tests tilecast_client_retry_tests \
  tilecast_client_ride_tests tilecast_faults_restart_test \
  tilecast_faults_limits_test tilecast_faults_worker_disk_test tilecast-coordinator \
  tilecast-worker tilecast
# halt_on_error: the first race fails the test that hit it. second_deadlock_stack: both stacks
# of a lock-order inversion. The suppressions cover uninstrumented Debian libraries only.
# Instrumented workers start and render several times slower; the integration harness stretches
# its bounded waits by this factor.
export TILECAST_TEST_TIMEOUT_SCALE=3
export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/tests/tsan.supp"
# The soak (label soak) runs in the ASan tier, under LeakSanitizer, not here. Of the tile-size x
# worker-count matrix (BitsEqualLocal, which checks bits and runs whole in the first tier) two
# corners run here: 3 workers with 1-pixel tiles (the most messages between the most threads) and
# 1 worker with the default tiles; the other six walk the same code and cost 75 s of 550.
ctest --test-dir "$tsan_dir" --output-on-failure -j "$(nproc)" --timeout 900 \
  -L 'integration|service|faults' \
  -E 'BitsEqualLocal\.SampleScenes/(1workers_tile(1 |16|whole)|3workers_tile(16|whole|default))'
echo "run-tests: ThreadSanitizer tier took $(($(date +%s) - start)) s (build + tests)"
