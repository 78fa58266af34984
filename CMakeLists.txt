cmake_minimum_required(VERSION 3.25)
project(tilecast VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
include(cmake/tilecast_flags.cmake)

# Every dependency comes from Debian bookworm packages (deploy/install-deps.sh).
find_package(glm REQUIRED)
find_package(embree 3.13 REQUIRED)
find_package(OpenImageIO REQUIRED)
# Imath's half (binary16 tile pixels, common/types/tile_codec.h); an OpenImageIO dependency.
find_package(Imath CONFIG REQUIRED)
include(cmake/fix_openimageio_target.cmake)
find_package(absl REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(assimp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)

option(TILECAST_BUILD_TESTS "Build the test suite" ON)
option(TILECAST_BUILD_BENCH "Build the benchmarks" ON)

# Libraries first, in dependency order: value types, the renderer core and image I/O (no gRPC),
# then the wire contract and its edge libraries (gRPC, Prometheus metrics), then the three
# programs.
foreach(component common/types common/sync worker/core worker/image worker/scene proto common/rpc common/wire
                  common/metrics server worker client)
  add_subdirectory(${component})
endforeach()

if(TILECAST_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TILECAST_BUILD_BENCH)
  add_subdirectory(bench)
endif()
