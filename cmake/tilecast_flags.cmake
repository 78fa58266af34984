# Warning and optimisation flags as INTERFACE targets, linked by every tilecast target.
add_library(tilecast_warnings INTERFACE)
target_compile_options(tilecast_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor -Wno-missing-field-initializers)
add_library(tilecast::warnings ALIAS tilecast_warnings)

add_library(tilecast_opt INTERFACE)
# The renderer must stay IEEE-exact: no -ffast-math, which would break the error-bounded ray
# offsets and the bit-identical images across tile sizes.
target_compile_options(tilecast_opt INTERFACE $<$<NOT:$<CONFIG:Debug>>:-O2> -march=x86-64-v2 -ffp-contract=off)
# -ffp-contract=off: no fused multiply-add, so every build and machine gives the same bits.
add_library(tilecast::opt ALIAS tilecast_opt)

option(TILECAST_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(TILECAST_SANITIZE)
  target_compile_options(tilecast_opt INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(tilecast_opt INTERFACE -fsanitize=address,undefined)
endif()
