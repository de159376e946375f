#include "core/cancellation.h"

#include "absl/strings/str_cat.h"

namespace gtgen::core {
namespace {
thread_local const Cancellation* current_cancellation = nullptr;
}  // namespace

const Cancellation* CurrentCancellation() { return current_cancellation; }

ScopedCancellation::ScopedCancellation(const Cancellation* flag) : outer_(current_cancellation) {
  current_cancellation = flag;
}

ScopedCancellation::~ScopedCancellation() { current_cancellation = outer_; }

absl::Status CancelledError(const char* where) {
  return absl::CancelledError(
      absl::StrCat(where, ": cancelled (the task's lease is gone or its job was cancelled)"));
}

}  // namespace gtgen::core
