#include "common/status_macros.h"

#include <memory>
#include <string>

#include <gtest/gtest.h>

namespace gtgen {
namespace {

absl::Status FailIfNegative(int x) {
  if (x < 0) return absl::InvalidArgumentError("negative");
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<int>> MakeIfPositive(int x) {
  if (x <= 0) return absl::OutOfRangeError("not positive");
  return std::make_unique<int>(x);
}

absl::Status Sum(int a, int b, int* out) {
  GTGEN_RETURN_IF_ERROR(FailIfNegative(a));
  GTGEN_RETURN_IF_ERROR(FailIfNegative(b));
  // Two on successive lines, one a move-only value.
  GTGEN_ASSIGN_OR_RETURN(std::unique_ptr<int> pa, MakeIfPositive(a));
  GTGEN_ASSIGN_OR_RETURN(std::unique_ptr<int> pb, MakeIfPositive(b));
  *out = *pa + *pb;
  return absl::OkStatus();
}

absl::StatusOr<std::string> AssignsAnExistingVariable(int x) {
  std::string text = "unchanged";
  std::unique_ptr<int> value;
  GTGEN_ASSIGN_OR_RETURN(value, MakeIfPositive(x));
  text = std::to_string(*value);
  return text;
}

TEST(StatusMacros, ReturnIfErrorPassesOkAndReturnsTheFirstError) {
  int out = 0;
  EXPECT_TRUE(Sum(2, 3, &out).ok());
  EXPECT_EQ(out, 5);
  const absl::Status s = Sum(-1, 3, &out);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "negative");
}

TEST(StatusMacros, AssignOrReturnReturnsTheStatusOfAnError) {
  int out = 0;
  EXPECT_EQ(Sum(0, 3, &out).code(), absl::StatusCode::kOutOfRange);
  EXPECT_EQ(Sum(3, 0, &out).code(), absl::StatusCode::kOutOfRange);
}

TEST(StatusMacros, AssignOrReturnAssignsAnExistingVariable) {
  EXPECT_EQ(*AssignsAnExistingVariable(7), "7");
  EXPECT_EQ(AssignsAnExistingVariable(-7).status().code(), absl::StatusCode::kOutOfRange);
}

}  // namespace
}  // namespace gtgen
