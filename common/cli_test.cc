#include "common/cli.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace gtgen::cli {
namespace {

TEST(ExitCodeFor, OneCodePerKindOfOutcome) {
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kOk), 0);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kInternal), 1);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kFailedPrecondition), 1);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kDataLoss), 1);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kInvalidArgument), 2);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kNotFound), 3);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kOutOfRange), 3);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kUnavailable), 4);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kDeadlineExceeded), 4);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kUnauthenticated), 5);
  EXPECT_EQ(ExitCodeFor(absl::StatusCode::kPermissionDenied), 5);
}

struct Result {
  std::optional<int> rc;
  std::string out, err;
  int n = 0;
};

Result ParseArgs(const std::vector<std::string>& args) {
  Result r;
  auto app = NewApp("prog sub", "a test program", /*with_version=*/true);
  app->add_option("--n", r.n, "a count")->type_name("N")->check(Integer(1, 64))
      ->capture_default_str();
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  r.rc = Parse(app.get(), args);
  r.out = ::testing::internal::GetCapturedStdout();
  r.err = ::testing::internal::GetCapturedStderr();
  return r;
}

TEST(Parse, GoesOnWithGoodArguments) {
  const Result r = ParseArgs({"--n", "7"});
  EXPECT_FALSE(r.rc.has_value()) << r.err;
  EXPECT_EQ(r.n, 7);
  EXPECT_EQ(ParseArgs({"--n=8", "--n", "9"}).n, 9);  // the last one counts
}

TEST(Parse, HelpAndVersionGoToStdoutWithExitZero) {
  Result r = ParseArgs({"--help"});
  EXPECT_EQ(r.rc, 0);
  EXPECT_EQ(r.err, "");
  EXPECT_NE(r.out.find("--n N"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(default: 0)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Exit status"), std::string::npos) << r.out;
  r = ParseArgs({"--version"});
  EXPECT_EQ(r.rc, 0);
  EXPECT_EQ(r.out, "prog sub " + Version() + "\n");
}

TEST(Parse, UnknownAndStrayArgumentsAreUsageErrorsNamingThem) {
  Result r = ParseArgs({"--bogus", "1"});
  EXPECT_EQ(r.rc, kExitUsage);
  EXPECT_EQ(r.err, "prog sub: unknown flag --bogus (see prog sub --help)\n");
  r = ParseArgs({"--bogus=1"});
  EXPECT_EQ(r.err, "prog sub: unknown flag --bogus (see prog sub --help)\n");
  r = ParseArgs({"extra"});
  EXPECT_EQ(r.rc, kExitUsage);
  EXPECT_EQ(r.err, "prog sub: unexpected argument 'extra' (see prog sub --help)\n");
  r = ParseArgs({"--n", "0"});
  EXPECT_EQ(r.rc, kExitUsage);
  EXPECT_EQ(r.err, "prog sub: --n: '0': expected an integer in [1, 64] (see prog sub --help)\n");
  r = ParseArgs({"--n"});
  EXPECT_EQ(r.rc, kExitUsage);
  EXPECT_NE(r.err.find("--n"), std::string::npos);
}

TEST(Validators, NumbersAreFiniteAndWhole) {
  std::string text = "nan";
  EXPECT_NE(Number()(text), "");
  text = "1e-7";
  EXPECT_EQ(Number()(text), "");
  text = "0";
  EXPECT_NE(PositiveNumber()(text), "");
  text = "5,0.5";
  EXPECT_EQ(PositiveList()(text), "");
  EXPECT_EQ(ParseList(text), (std::vector<double>{5.0, 0.5}));
  text = "5,,1";
  EXPECT_NE(PositiveList()(text), "");
}

}  // namespace
}  // namespace gtgen::cli
