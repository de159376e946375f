#include "client/problem_flags.h"

#include <algorithm>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace gtgen::client {
namespace {

// The flags parsed by an App holding only the problem flags; the exit code
// of cli::Parse (nullopt: parsed) and its stderr.
struct Parsed {
  ProblemFlags given;
  std::optional<int> exit_code;
  std::string err;
};

Parsed ParseArgs(const std::vector<std::string>& args) {
  Parsed p;
  auto app = cli::NewApp("test", "problem flags");
  AddProblemFlags(app.get(), &p.given, /*with_reuse_nominal=*/true);
  ::testing::internal::CaptureStderr();
  p.exit_code = cli::Parse(app.get(), args);
  p.err = ::testing::internal::GetCapturedStderr();
  return p;
}

ProblemFlags Parse(const std::vector<std::string>& args) {
  const Parsed p = ParseArgs(args);
  EXPECT_FALSE(p.exit_code.has_value()) << p.err;
  return p.given;
}

TEST(ProblemFlags, NoFlagsGiveNothingAndKeepTheCoreDefaults) {
  const ProblemFlags given = Parse({});
  EXPECT_FALSE(given.Any());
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
             "--rtol", "1e-10", "--variable-mass", "--no-reuse-nominal",
             "--table-tolerance", "h=3,gain=0.01", "--max-grid-points", "30"});
  EXPECT_TRUE(given.Any());
  EXPECT_EQ(given.final_time_s, 250.5);
  EXPECT_EQ(given.grid_points, 6);
  const core::ProblemOptions o = given.ApplyTo(core::ProblemOptions{});
  EXPECT_EQ(o.final_time_s, 250.5);
  EXPECT_EQ(o.grid_points, 6);
  EXPECT_EQ(o.delta_h_ft, 0.1);
  EXPECT_EQ(o.delta_gamma_rad, 2e-7);
  EXPECT_EQ(o.integration_rtol, 1e-10);
  EXPECT_EQ(o.table_tolerance.h_ft, 3.0);
  EXPECT_EQ(o.table_tolerance.gain_fraction, 0.01);
  EXPECT_EQ(o.max_grid_points, 30);
  EXPECT_TRUE(o.variable_mass);
  EXPECT_FALSE(o.reuse_nominal);
}

TEST(ProblemFlags, AnExplicitZeroOrNegativeIsKeptForTheValidatorToSee) {
  const ProblemFlags given = Parse({"--final-time", "0", "--grid", "0", "--delta-h", "-0.05"});
  EXPECT_EQ(given.final_time_s, 0.0);
  EXPECT_EQ(given.grid_points, 0);
  EXPECT_EQ(given.delta_h_ft, -0.05);
}

TEST(ProblemFlags, ANonNumberIsAUsageErrorNamingTheFlag) {
  for (const std::string name : {"final-time", "grid", "table-tolerance", "max-grid-points",
                                 "delta-h", "delta-gamma", "rtol"}) {
    for (const std::string value : {"abc", "nan", "1x"}) {
      const Parsed p = ParseArgs({"--" + name, value});
      EXPECT_EQ(p.exit_code, cli::kExitUsage) << name << " " << value;
      EXPECT_NE(p.err.find("--" + name), std::string::npos) << p.err;
      EXPECT_EQ(std::count(p.err.begin(), p.err.end(), '\n'), 1) << p.err;
    }
  }
}

TEST(ProblemFlags, TheHelpShowsTheCoreDefaultsWithTheirUnits) {
  ProblemFlags given;
  auto app = cli::NewApp("test", "problem flags");
  AddProblemFlags(app.get(), &given, /*with_reuse_nominal=*/false);
  const std::string help = app->help();
  for (const char* part : {"--delta-h FT", "(default: 0.05)", "--delta-gamma RAD",
                           "(default: 1e-07)", "--rtol R", "(default: 1e-11)", "--grid N",
                           "--final-time S", "--variable-mass"}) {
    EXPECT_NE(help.find(part), std::string::npos) << part << "\n" << help;
  }
  EXPECT_EQ(help.find("--no-reuse-nominal"), std::string::npos);
}

}  // namespace
}  // namespace gtgen::client
