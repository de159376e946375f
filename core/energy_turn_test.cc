// Tests of the energy-turn model (core/energy_turn.h) on the F-4, at the
// multipliers of a converged nominal (grid 6) and of 3-D members:
//  - the horizontal lift minimizes the reduced Hamiltonian over u_h (a scan
//    of the admissible u_h at level flight);
//  - the altitude is a local minimum of H_r in h: central differences of
//    H_r give |dH_r/dh| / (d2H_r/dh2) below kStationaryToleranceFt;
//  - heading 0 with lambda_chi = 0 flies wings level (u_h = 0);
//  - at lift-off energy the minimum is the ground, h = 0;
//  - no level flight (E below any flyable altitude) is NOT_FOUND, naming E.
// And the energy-turn start rule on a small lattice: each member's start
// altitude is the fixed point h(0) = h*(e) + h_ET(psi) - h_ET(0) within
// kStartRuleToleranceFt, and heading 0 is the symmetric table's column.
#include "core/energy_turn.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "core/heading_lattice.h"
#include "core/nominal_solve.h"

namespace gtgen::core {
namespace {

constexpr int kGridPoints = 6;
// A scan of u_h over the admissible interval: this many points; the closed
// form is no worse than the best of them but for rounding (relative).
constexpr int kUhScanPoints = 2001;
constexpr double kRoundingTolerance = 1e-13;
// The found altitude against the stationary point of H_r by central
// differences (steps kFirstStepFt, kSecondStepFt): the Newton correction
// |H_r'| / H_r'' stays below this [ft] (the golden section stops at 1e-4 ft;
// the differences' own error is about 1e-3 ft).
constexpr double kFirstStepFt = 1.0;
constexpr double kSecondStepFt = 20.0;
constexpr double kStationaryToleranceFt = 1e-2;

struct Fixture {
  Aircraft aircraft;
  NominalResult nominal;
  ProblemOptions options;
};

const Fixture& F4() {
  static const Fixture* f = [] {
    auto* out = new Fixture;
    auto ac = Aircraft::Load("f4");
    EXPECT_TRUE(ac.ok()) << ac.status();
    out->aircraft = *ac;
    out->options.grid_points = kGridPoints;
    auto nominal = SolveNominal(out->aircraft, out->options, nullptr, 2);
    EXPECT_TRUE(nominal.ok()) << nominal.status();
    out->nominal = *nominal;
    return out;
  }();
  return *f;
}

TEST(EnergyTurn, HorizontalLiftMinimizesTheReducedHamiltonian) {
  const Fixture& f = F4();
  const TurningSystem sys(f.aircraft);
  const Vec6& y = f.nominal.grid_states[2];
  const double chi = -0.5;
  for (double lambda_chi : {-2e4, -3e3, 0.0, 5e3}) {
    double uh = 0.0;
    const double best = ReducedHamiltonian(sys, y[kEnergy], y[kAltitude], chi, y[kLambdaE],
                                           lambda_chi, &uh);
    ASSERT_TRUE(std::isfinite(best)) << lambda_chi;
    const FlightPoint<double> p = sys.symmetric().Flight(y[kEnergy], y[kAltitude]);
    const double uv = f.aircraft.weight_lbf() / (p.qbar_psf * f.aircraft.wing_area_ft2());
    const double bound = sys.LiftBound(p);
    const double uh_max = std::sqrt(bound * bound - uv * uv);
    Vec8 yy = Vec8::Zero();
    yy[kTurnEnergy] = y[kEnergy];
    yy[kTurnAltitude] = y[kAltitude];
    yy[kTurnHeading] = chi;
    yy[kTurnLambdaE] = y[kLambdaE];
    yy[kTurnLambdaChi] = lambda_chi;
    double scan_min = std::numeric_limits<double>::infinity();
    for (int i = 0; i < kUhScanPoints; ++i) {
      const double u = -uh_max + 2.0 * uh_max * i / (kUhScanPoints - 1);
      scan_min = std::min(scan_min, sys.HamiltonianAt(yy.data(), p, uv, u));
    }
    EXPECT_LE(best, scan_min + kRoundingTolerance * std::abs(scan_min)) << lambda_chi;
    EXPECT_LE(std::abs(uh), uh_max * (1.0 + kRoundingTolerance)) << lambda_chi;
    if (lambda_chi == 0.0) {
      EXPECT_EQ(uh, 0.0);
    }
  }
}

TEST(EnergyTurn, AltitudeIsALocalMinimumInAltitude) {
  const Fixture& f = F4();
  const TurningSystem sys(f.aircraft);
  for (int k = 1; k < kGridPoints; ++k) {
    const Vec6& y = f.nominal.grid_states[k];
    for (double lambda_chi : {0.0, -5e3}) {
      const double chi = lambda_chi == 0.0 ? 0.0 : -0.3;
      auto et = EnergyTurnAltitude(sys, y[kEnergy], chi, y[kLambdaE], lambda_chi, y[kAltitude]);
      ASSERT_TRUE(et.ok()) << k << " " << et.status();
      auto hr = [&](double h) {
        return ReducedHamiltonian(sys, y[kEnergy], h, chi, y[kLambdaE], lambda_chi);
      };
      const double h = et->altitude_ft;
      const double d1 = (hr(h + kFirstStepFt) - hr(h - kFirstStepFt)) / (2.0 * kFirstStepFt);
      const double d2 = (hr(h + kSecondStepFt) - 2.0 * hr(h) + hr(h - kSecondStepFt)) /
                        (kSecondStepFt * kSecondStepFt);
      EXPECT_GT(d2, 0.0) << k;
      EXPECT_LT(std::abs(d1) / d2, kStationaryToleranceFt) << k << " h_ET " << h;
      EXPECT_EQ(et->reduced_hamiltonian, hr(h));
      std::printf("grid %d lambda_chi %g: h* %.1f ft, h_ET %.1f ft, u_h %.4g\n", k, lambda_chi,
                  y[kAltitude], h, et->u_h);
    }
  }
}

TEST(EnergyTurn, AtLiftOffTheMinimumIsTheGround) {
  const Fixture& f = F4();
  const TurningSystem sys(f.aircraft);
  const Vec6& y = f.nominal.grid_states[0];
  auto et = EnergyTurnAltitude(sys, y[kEnergy], 0.0, y[kLambdaE], 0.0, y[kAltitude]);
  ASSERT_TRUE(et.ok()) << et.status();
  EXPECT_EQ(et->altitude_ft, 0.0);
  const double h0 = ReducedHamiltonian(sys, y[kEnergy], 0.0, 0.0, y[kLambdaE], 0.0);
  for (double h : {1.0, 10.0, 100.0}) {
    EXPECT_GT(ReducedHamiltonian(sys, y[kEnergy], h, 0.0, y[kLambdaE], 0.0), h0) << h;
  }
}

TEST(EnergyTurn, NoLevelFlightIsNotFound) {
  const Fixture& f = F4();
  const TurningSystem sys(f.aircraft);
  const Vec6& y = f.nominal.grid_states[0];
  // 50 ft of energy: at most 57 ft/s, far below any level-flight speed.
  auto et = EnergyTurnAltitude(sys, 50.0, 0.0, y[kLambdaE], 0.0, 0.0);
  EXPECT_EQ(et.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(et.status().message().find("E = 50 ft"), std::string::npos) << et.status();
}

TEST(EnergyTurn, StartRuleIsAFixedPointAndKeepsHeadingZero) {
  const Fixture& f = F4();
  const TurningSystem sys(f.aircraft);
  ProblemOptions o = f.options;
  o.heading_to_go_deg = {0.0, 10.0, 20.0};
  o.start_rule = StartRule::kEnergyTurn;
  ProblemOptions sym = o;
  sym.start_rule = StartRule::kSymmetricNominal;
  for (int k : {0, 1}) {
    auto chain = SolveHeadingChain(f.aircraft, o, f.nominal, k);
    ASSERT_TRUE(chain.ok()) << chain.status();
    auto plain = SolveHeadingChain(f.aircraft, sym, f.nominal, k);
    ASSERT_TRUE(plain.ok()) << plain.status();
    const double h_star = f.nominal.grid_states[k][kAltitude];
    ASSERT_TRUE(chain->members[0].converged);
    EXPECT_EQ(chain->members[0].start_altitude_ft, h_star);
    EXPECT_EQ(chain->members[0].u_v, plain->members[0].u_v);
    const AnySolution& s0 = chain->members[0].solution;
    const double energy = f.nominal.grid_states[k][kEnergy];
    auto et0 = EnergyTurnAltitude(sys, energy, 0.0,
                                  s0.nodes[0][kTurnLambdaE], 0.0, h_star);
    ASSERT_TRUE(et0.ok()) << et0.status();
    for (size_t j = 1; j < chain->members.size(); ++j) {
      const HeadingMember& m = chain->members[j];
      if (!m.converged) continue;
      const Eigen::VectorXd& y0 = m.solution.nodes[0];
      auto et = EnergyTurnAltitude(sys, energy, -m.heading_to_go_deg * kRadPerDeg,
                                   y0[kTurnLambdaE], y0[kTurnLambdaChi],
                                   et0->altitude_ft + (m.start_altitude_ft - h_star));
      ASSERT_TRUE(et.ok()) << et.status();
      const double rule = h_star + et->altitude_ft - et0->altitude_ft;
      EXPECT_NEAR(m.start_altitude_ft, rule, 2.0 * kStartRuleToleranceFt) << k << " " << j;
      std::printf("grid %d heading %.0f deg: h* %.1f ft, energy-turn start %.1f ft (shift %.1f ft)\n",
                  k, m.heading_to_go_deg, h_star, m.start_altitude_ft, m.start_altitude_ft - h_star);
    }
  }
}

}  // namespace
}  // namespace gtgen::core
