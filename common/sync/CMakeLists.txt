# tilecast::sync: absl::Mutex/CondVar wrappers annotated for clang's -Wthread-safety and made
# visible to ThreadSanitizer (Debian's libabsl is not instrumented). Header only.
add_library(tilecast_sync INTERFACE)
add_library(tilecast::sync ALIAS tilecast_sync)
target_include_directories(tilecast_sync INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_sync INTERFACE absl::synchronization absl::time)
