// Early-return helpers for absl::Status / absl::StatusOr, the one copy for
// every library (storage/, proto/, server/, worker/, client/; core/ may use it).
//
//   GTGEN_RETURN_IF_ERROR(expr);
//     `expr` is an absl::Status; if it is not OK, the enclosing function
//     returns it.
//   GTGEN_ASSIGN_OR_RETURN(lhs, expr);
//     `expr` is an absl::StatusOr<T>; if it holds an error, the enclosing
//     function returns its status, otherwise its value is moved into `lhs`
//     (a declaration such as `Statement st` or an existing variable). A
//     statement, not an expression: do not use it as the body of an
//     unbraced if/else. At most one per line.
#ifndef GTGEN_COMMON_STATUS_MACROS_H_
#define GTGEN_COMMON_STATUS_MACROS_H_

#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define GTGEN_RETURN_IF_ERROR(expr)                                      \
  do {                                                                   \
    if (::absl::Status gtgen_status_ = (expr); !gtgen_status_.ok()) {    \
      return gtgen_status_;                                              \
    }                                                                    \
  } while (0)

#define GTGEN_ASSIGN_OR_RETURN(lhs, expr) \
  GTGEN_ASSIGN_OR_RETURN_IMPL_(GTGEN_STATUS_CONCAT_(gtgen_status_or_, __LINE__), lhs, expr)

// Implementation details of the macros above.
#define GTGEN_ASSIGN_OR_RETURN_IMPL_(var, lhs, expr) \
  auto var = (expr);                                 \
  if (!var.ok()) return var.status();                \
  lhs = std::move(*var)
#define GTGEN_STATUS_CONCAT_(a, b) GTGEN_STATUS_CONCAT_IMPL_(a, b)
#define GTGEN_STATUS_CONCAT_IMPL_(a, b) a##b

#endif  // GTGEN_COMMON_STATUS_MACROS_H_
