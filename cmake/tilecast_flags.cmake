# Warning and optimisation flags as INTERFACE targets, linked by every tilecast target.
add_library(tilecast_warnings INTERFACE)
target_compile_options(tilecast_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wnon-virtual-dtor -Wno-missing-field-initializers
  $<$<CXX_COMPILER_ID:GNU>:-Wshadow=local>
  # clang checks the ABSL_GUARDED_BY / ABSL_*_LOCKS_* annotations (server/sync.h); a violation
  # is a build error, not a warning to scroll past.
  $<$<CXX_COMPILER_ID:Clang>:-Wthread-safety -Werror=thread-safety>)
add_library(tilecast::warnings ALIAS tilecast_warnings)

add_library(tilecast_opt INTERFACE)
# The renderer must stay IEEE-exact: no -ffast-math, which would break the error-bounded ray
# offsets and the bit-identical images across tile sizes.
target_compile_options(tilecast_opt INTERFACE
  $<$<NOT:$<CONFIG:Debug>>:$<IF:$<BOOL:$<TARGET_PROPERTY:TILECAST_HOT_PATH>>,-O3,-O2>>
  -march=x86-64-v2 -ffp-contract=off -fno-math-errno)
# -O3 for the targets that set TILECAST_HOT_PATH (the renderer core, where the rays are cast):
# the same bits as -O2 (no reassociation without -ffast-math), and the Whitted scene's render
# -10 % (bench/results/speed.md). -O2 elsewhere: the service's code is not hot and compiles faster.
# -ffp-contract=off: no fused multiply-add, so every build and machine gives the same bits.
# -fno-math-errno: std::sqrt becomes one sqrtss with no errno branch and call; it changes no value
# (nothing in tilecast reads errno after maths).
add_library(tilecast::opt ALIAS tilecast_opt)
# RelWithDebInfo (the default of deploy/build.sh) keeps line tables, not full debug information:
# backtraces, perf and sanitizer reports still name functions, files and lines, and the CI build on
# 2 cores compiles faster (server/coordinator.cpp with g++ 12: 30.5 s with -g, 19.7 s with -g0).
# TILECAST_FULL_DEBUG_INFO=ON restores -g, for stepping through locals in a debugger.
option(TILECAST_FULL_DEBUG_INFO "Full -g debug information in RelWithDebInfo builds" OFF)
if(NOT TILECAST_FULL_DEBUG_INFO)
  target_compile_options(tilecast_opt INTERFACE
    $<$<AND:$<CXX_COMPILER_ID:GNU>,$<CONFIG:RelWithDebInfo>>:-g1>)
endif()

# AddressSanitizer + UndefinedBehaviorSanitizer tier (deploy/run-tests.sh builds build-asan with
# clang and this on): every UB report is fatal, so a test or fuzz input that hits one fails. With
# clang, fuzzer-no-link adds libFuzzer's coverage instrumentation to every library, so the fuzz
# targets of tests/fuzz are guided by tilecast's own branches.
option(TILECAST_ASAN "Build with AddressSanitizer and UndefinedBehaviorSanitizer (and fuzz targets)" OFF)
# Both sanitizer tiers keep line tables only: their reports need function names, files and lines,
# not variables and types. Measured on server/coordinator.cpp under TSAN: 8 % less compile time
# and an object of 3.1 MB instead of 7.1 MB, which the links of every test binary read.
set(tilecast_sanitizer_debug $<$<AND:$<CXX_COMPILER_ID:Clang>,$<NOT:$<CONFIG:Debug>>>:-gline-tables-only>)
if(TILECAST_ASAN)
  target_compile_options(tilecast_opt INTERFACE ${tilecast_sanitizer_debug} -fsanitize=address,undefined
    -fno-sanitize-recover=undefined -fno-omit-frame-pointer
    $<$<CXX_COMPILER_ID:Clang>:-fsanitize=fuzzer-no-link>)
  target_link_options(tilecast_opt INTERFACE -fsanitize=address,undefined
    -fno-sanitize-recover=undefined)
endif()

# ThreadSanitizer tier (deploy/run-tests.sh builds build-tsan with clang and this on). Debian's
# gRPC, protobuf and absl are not instrumented: tests/tsan.supp lists what that costs, and
# server/sync.h makes the coordinator's absl::Mutex visible to TSAN.
option(TILECAST_TSAN "Build with ThreadSanitizer" OFF)
if(TILECAST_TSAN)
  if(TILECAST_ASAN)
    message(FATAL_ERROR "TILECAST_TSAN and TILECAST_ASAN cannot be combined")
  endif()
  target_compile_options(tilecast_opt INTERFACE ${tilecast_sanitizer_debug} -fsanitize=thread
    -fno-omit-frame-pointer)
  target_link_options(tilecast_opt INTERFACE -fsanitize=thread)
endif()
