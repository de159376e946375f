#include "client/problem_flags.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace gtgen::client {
namespace {

ProblemFlags Parse(const std::vector<std::string>& args) {
  auto flags = Flags::Parse(args, kProblemValueFlags, {"variable-mass", "no-reuse-nominal"});
  EXPECT_TRUE(flags.ok()) << flags.status();
  auto given = ParseProblemFlags(*flags);
  EXPECT_TRUE(given.ok()) << given.status();
  return *given;
}

TEST(ProblemFlags, NoFlagsGiveNothingAndKeepTheCoreDefaults) {
  const ProblemFlags given = Parse({});
  EXPECT_FALSE(given.final_time_s || given.grid_points || given.delta_h_ft ||
               given.delta_gamma_rad || given.integration_rtol);
  EXPECT_FALSE(given.variable_mass);
  EXPECT_FALSE(given.no_reuse_nominal);
  const core::ProblemOptions defaults;
  const core::ProblemOptions o = given.ApplyTo(defaults);
  EXPECT_EQ(core::ToJson(o), core::ToJson(defaults));
}

TEST(ProblemFlags, EachFlagGivenIsWrittenOverTheOptions) {
  const ProblemFlags given =
      Parse({"--final-time", "250.5", "--grid=6", "--delta-h", "0.1", "--delta-gamma", "2e-7",
             "--rtol", "1e-10", "--variable-mass", "--no-reuse-nominal"});
  EXPECT_EQ(given.final_time_s, 250.5);
  EXPECT_EQ(given.grid_points, 6);
  const core::ProblemOptions o = given.ApplyTo(core::ProblemOptions{});
  EXPECT_EQ(o.final_time_s, 250.5);
  EXPECT_EQ(o.grid_points, 6);
  EXPECT_EQ(o.delta_h_ft, 0.1);
  EXPECT_EQ(o.delta_gamma_rad, 2e-7);
  EXPECT_EQ(o.integration_rtol, 1e-10);
  EXPECT_TRUE(o.variable_mass);
  EXPECT_FALSE(o.reuse_nominal);
}

TEST(ProblemFlags, AnExplicitZeroIsKeptForTheValidatorToSee) {
  const ProblemFlags given = Parse({"--final-time", "0", "--grid", "0"});
  EXPECT_EQ(given.final_time_s, 0.0);
  EXPECT_EQ(given.grid_points, 0);
}

TEST(ProblemFlags, ANonNumberIsAnErrorNamingTheFlag) {
  for (const std::string& name : kProblemValueFlags) {
    auto flags = Flags::Parse({"--" + name, "abc"}, kProblemValueFlags, {});
    ASSERT_TRUE(flags.ok());
    const auto given = ParseProblemFlags(*flags);
    EXPECT_EQ(given.status().code(), absl::StatusCode::kInvalidArgument) << name;
    EXPECT_NE(given.status().message().find("--" + name), std::string::npos)
        << given.status();
  }
}

}  // namespace
}  // namespace gtgen::client
