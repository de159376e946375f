// Closed-loop check of the default F-4 table (40 grid points): the guided
// point-mass flight from disturbed states rejoins the optimal solution from
// the same state (issue "numerical core", Done means; report §2.9).
#include "core/simulate.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"

namespace gtgen::core {
namespace {

constexpr int kGridPoints = 40;                    // the default table: the splines need it
constexpr double kMaxRangeDeficitFraction = 2e-3;  // 0.2% of the optimal range (issue)
constexpr double kReportDeficitFt = 600.0;         // report §2.9, +15000 ft disturbance
constexpr double kRejoinAltitudeFt = 200.0;        // guided end altitude near the dash point

struct Fixture {
  Aircraft aircraft;
  GainTable table;
};

const Fixture& F4() {
  static const Fixture* fixture = [] {
    auto* f = new Fixture;
    auto ac = Aircraft::Load("f4");
    EXPECT_TRUE(ac.ok()) << ac.status();
    f->aircraft = *ac;
    ProblemOptions o;
    o.grid_points = kGridPoints;
    auto table = RunLocal(f->aircraft, o, 2);
    EXPECT_TRUE(table.ok()) << table.status();
    f->table = *table;
    return f;
  }();
  return *fixture;
}

class ClosedLoop : public ::testing::TestWithParam<double> {};

TEST_P(ClosedLoop, GuidedFlightRejoinsTheOptimalPath) {
  const Fixture& f = F4();
  SimulationOptions o;
  o.altitude_offset_ft = GetParam();
  auto r = SimulateClosedLoop(f.aircraft, f.table, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_GE(r->range_deficit_ft, -1.0) << "guided flight cannot beat the optimum";
  EXPECT_LT(r->range_deficit_ft, kMaxRangeDeficitFraction * r->optimal_range_ft);
  EXPECT_LT(std::abs(r->guided.back().h_ft - f.table.dash().altitude_ft), kRejoinAltitudeFt);
  if (GetParam() == 15000.0) {
    EXPECT_LT(r->range_deficit_ft, kReportDeficitFt);
  }
  std::printf("offset %+.0f ft: start E %.1f ft, deficit %.2f ft of %.1f ft, max |dh| %.1f ft\n",
              GetParam(), r->start_energy_ft, r->range_deficit_ft, r->optimal_range_ft,
              r->max_altitude_difference_ft);
}

INSTANTIATE_TEST_SUITE_P(Offsets, ClosedLoop,
                         ::testing::Values(1000.0, 5000.0, 15000.0, -5000.0, -10000.0));

TEST(ClosedLoopInput, UnflyableDisturbanceIsRefusedWithAReason) {
  const Fixture& f = F4();
  SimulationOptions o;
  o.altitude_offset_ft = 1e6;  // above every grid energy
  auto r = SimulateClosedLoop(f.aircraft, f.table, o);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("flyable"), std::string::npos);
}

}  // namespace
}  // namespace gtgen::core
