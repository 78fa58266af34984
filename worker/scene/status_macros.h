// Early-return helpers for absl::Status, private to the scene loader (this abseil version does not
// export its own RETURN_IF_ERROR / ASSIGN_OR_RETURN).
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define TILECAST_SCENE_CONCAT_INNER(a, b) a##b
#define TILECAST_SCENE_CONCAT(a, b) TILECAST_SCENE_CONCAT_INNER(a, b)

#define SCENE_RETURN_IF_ERROR(expr)                                 \
  do {                                                              \
    if (absl::Status scene_status_ = (expr); !scene_status_.ok()) { \
      return scene_status_;                                         \
    }                                                               \
  } while (false)

#define SCENE_ASSIGN_OR_RETURN_IMPL(statusor, lhs, expr)   \
  auto statusor = (expr);                                  \
  if (!statusor.ok()) return std::move(statusor).status(); \
  lhs = *std::move(statusor)

// SCENE_ASSIGN_OR_RETURN(auto x, Foo()); declares x, or returns Foo()'s error.
#define SCENE_ASSIGN_OR_RETURN(lhs, expr) \
  SCENE_ASSIGN_OR_RETURN_IMPL(TILECAST_SCENE_CONCAT(scene_statusor_, __COUNTER__), lhs, expr)
