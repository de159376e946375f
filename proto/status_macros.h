// Early-return helpers for absl::Status / absl::StatusOr, shared by the
// service libraries (proto/, server/, worker/, client/).
#ifndef GTGEN_PROTO_STATUS_MACROS_H_
#define GTGEN_PROTO_STATUS_MACROS_H_

#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define GTGEN_RETURN_IF_ERROR(expr)                   \
  do {                                                \
    if (::absl::Status s_ = (expr); !s_.ok()) return s_; \
  } while (0)

#define GTGEN_ASSIGN_OR_RETURN(lhs, expr) \
  GTGEN_ASSIGN_OR_RETURN_IMPL_(GTGEN_STATUS_CONCAT_(status_or_, __LINE__), lhs, expr)
#define GTGEN_ASSIGN_OR_RETURN_IMPL_(var, lhs, expr) \
  auto var = (expr);                                 \
  if (!var.ok()) return var.status();                \
  lhs = std::move(*var)
#define GTGEN_STATUS_CONCAT_(a, b) GTGEN_STATUS_CONCAT_IMPL_(a, b)
#define GTGEN_STATUS_CONCAT_IMPL_(a, b) a##b

#endif  // GTGEN_PROTO_STATUS_MACROS_H_
