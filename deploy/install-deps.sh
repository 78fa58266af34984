#!/usr/bin/env bash
# Installs the Debian bookworm packages tilecast needs to build, test and benchmark.
# Idempotent: packages already present are not touched, and apt is not called at all
# when nothing is missing.
set -euo pipefail

# What building the three programs needs (TILECAST_DEPS=programs installs only these: the build
# stage of deploy/Dockerfile).
program_packages=(
  build-essential cmake ninja-build pkg-config
  # openimageio-tools: Debian's OpenImageIO CMake package refers to its command-line tools
  # (/usr/bin/iconvert, ...), and find_package(OpenImageIO) fails without them.
  libglm-dev libembree-dev libopenimageio-dev openimageio-tools libimath-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libabsl-dev libssl-dev
  libcli11-dev nlohmann-json3-dev libspdlog-dev libassimp-dev
  # The coordinator's job store (server/sqlite_job_store.cpp).
  libsqlite3-dev
  # --metrics-listen: the Prometheus text format of common/metrics (prometheus-cpp's core).
  prometheus-cpp-dev
  # --web-listen: the dashboard's HTTP server (server/web).
  libcpp-httplib-dev
)
# What the test suite needs besides.
test_packages=(
  git libgtest-dev libgmock-dev
  # promtool (from Debian's prometheus package; it also brings the server and its systemd unit,
  # which the tests do not use): tests/integration runs `promtool check metrics` on every
  # scrape, and fails without it.
  prometheus
  # openssl: deploy/make-test-ca.sh (the security tests make their certificates with it).
  openssl
  # The sanitizer tiers of deploy/run-tests.sh: clang-14 (with -Wthread-safety) and its
  # runtimes, which Debian ships in libclang-rt-14-dev: TSAN, ASan, UBSan and libFuzzer
  # (-fsanitize=fuzzer links its libclang_rt.fuzzer, so no separate libfuzzer-14-dev is needed).
  clang libclang-rt-14-dev
  # ccache: deploy/build.sh uses it when present, and the containers tests lend its cache to the
  # image's build stage, so deploy/Dockerfile does not compile everything a second time.
  ccache
  # The load-test tool and its test (tests/loadtest): Debian's python3 with matplotlib (which
  # brings numpy) for the cost model, the simulation and the plots, and iproute2 for the netem
  # probe.
  python3 python3-matplotlib iproute2
  # The dashboard's browser test (tests/web, label web) and its benchmark: a real, headless
  # browser driven by selenium.
  chromium chromium-driver python3-selenium
)
build_packages=("${program_packages[@]}" "${test_packages[@]}")
# Tools for the benchmarks and development: Embree's own viewer and viewer_stream and POV-Ray
# (side-by-side benchmarks), GNU time (peak memory), clang-format. Building, rendering and the
# tests need none of them, so they are installed only with TILECAST_WITH_TOOLS=1 (see
# bench/README.md).
tool_packages=(embree-tools povray time clang-format)

if [[ "${TILECAST_DEPS:-all}" == programs ]]; then
  wanted=("${program_packages[@]}")
else
  wanted=("${build_packages[@]}")
fi
if [[ "${TILECAST_WITH_TOOLS:-0}" == 1 ]]; then
  wanted+=("${tool_packages[@]}")
fi

missing=()
for pkg in "${wanted[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#wanted[@]} packages present"
  exit 0
fi

if [[ $(id -u) -ne 0 ]]; then
  SUDO=sudo
else
  SUDO=
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
