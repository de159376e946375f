// Tests of the state-Euler system (core/dynamics.h) on the built-in aircraft
// "f4" and "seed-interceptor": the AD right-hand side against central
// differences of the Hamiltonian, the AD Jacobian against central differences
// of the right-hand side, the C_L gradient against central differences of C_L,
// C_L against a brute-force minimization of H over C_L, and the equilibrium at
// the dash point of core/envelope.h.
//
// Finite differences are taken in scaled coordinates: component j is stepped by
// kRelativeStep * kTypicalMagnitude[j] (E, h ~ 1e4 ft, gamma ~ 0.1 rad,
// lambda_E ~ 0.5, lambda_h ~ 0.1, lambda_gamma ~ 1000 ft/rad), and errors are
// compared in the same scaled coordinates, so that every component counts
// alike. The test states sit away from the spline knots of the atmosphere
// (every 1000 ft) and the thrust lattice (every 5000 ft): at a knot the third
// derivative of a cubic spline jumps and a central quotient of the Jacobian is
// only O(step) accurate there.
#include "core/dynamics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/envelope.h"
#include "core/units.h"
#include "tests/testing/flow_checks.h"
#include "gtest/gtest.h"

namespace gtgen::core {
namespace {

// Central-difference step, relative to each component's typical magnitude:
// truncation (step^2 ~ 1e-10) and rounding (1e-16 / step ~ 1e-11) both small.
constexpr double kRelativeStep = 1e-5;
// Rhs vs the symplectic gradient of H by central differences, per scaled
// component, relative to the size of H (max(|H|, V)); observed <= 4e-8.
constexpr double kGradientTolerance = 1e-6;
// Jacobian vs central differences of Rhs, per scaled entry: relative to the
// entry (observed <= 3e-8 away from knots) ...
constexpr double kJacobianRelTolerance = 1e-5;
// ... plus this fraction of the largest scaled entry (entries that are zero or
// 1e9 times smaller than the largest are only checked to rounding).
constexpr double kJacobianAbsTolerance = 1e-9;
// ClGradient vs central differences of Cl, per scaled component, relative to
// max(|C_L|, largest scaled component): truncation + rounding as above.
constexpr double kClGradientTolerance = 1e-6;
// Points of the brute-force C_L scan over [-C_Lmax, C_Lmax]: the grid spacing
// (~1e-5) bounds how far the best grid point may lie from the optimum.
constexpr int kClScanPoints = 200001;
// H at the optimal C_L may exceed the best grid value by rounding only
// (relative to max(|H|, V)).
constexpr double kHamiltonianRoundingTolerance = 1e-13;
// At the dash point each scaled rate |dy_i/dt| / kTypicalMagnitude[i] must be
// below this fraction of the natural rate g/V [1/s]: the dash-point Newton
// converges to ~1e-10 relative and the equilibrium costates solve an affine
// equation exactly.
constexpr double kEquilibriumTolerance = 1e-9;
// H = -V at the dash point (gamma = 0, L = W, T = D): rounding and the Newton
// residual only.
constexpr double kDashHamiltonianTolerance = 1e-10;
// LoadFactor against q S C_L / W from Flight(): same formula, rounding only.
constexpr double kLoadFactorTolerance = 1e-13;

// Typical magnitude of each component of y (E, h [ft], gamma [rad], lambda_E,
// lambda_h, lambda_gamma [ft/rad]).
Vec6 TypicalMagnitude() {
  Vec6 s;
  s << 1e4, 1e4, 0.1, 0.5, 0.1, 1000.0;
  return s;
}

const Aircraft& LoadAircraft(const std::string& name) {
  static const Aircraft* f4 = new Aircraft(*Aircraft::Load("f4"));
  static const Aircraft* seed = new Aircraft(*Aircraft::Load("seed-interceptor"));
  return name == "f4" ? *f4 : *seed;
}

// A test state: either a fixed vector or (near_dash) an offset from the dash
// point of the aircraft with its equilibrium costates.
struct StateCase {
  std::string aircraft;
  std::string name;
  Vec6 y;                   // the state (or, for near_dash, unused)
  bool near_dash = false;
  bool expect_clamp = false;  // |lambda_gamma g / (2 K lambda_E V^2)| > C_Lmax
};

// Short gtest names for the parameter (instead of a byte dump).
void PrintTo(const StateCase& c, std::ostream* os) { *os << c.aircraft << " " << c.name; }

Vec6 V6(double a, double b, double c, double d, double e, double f) {
  Vec6 y;
  y << a, b, c, d, e, f;
  return y;
}

std::vector<StateCase> Cases() {
  std::vector<StateCase> c;
  // F-4: Mach 0.73 at 5300 ft climbing at 0.15 rad, C_L ~ 0.36.
  c.push_back({"f4", "ClimbLow", V6(15300, 5300, 0.15, -0.6, 0.05, -1100)});
  // F-4: Mach 1.3 at 35400 ft, lambda_gamma > 0, so C_L < 0 (push-over).
  c.push_back({"f4", "ClimbHigh", V6(60000, 35400, 0.05, -0.5, -0.1, 300)});
  c.push_back({"f4", "NearDash", Vec6::Zero(), true});
  // F-4: Mach 0.45, unclamped C_L ~ 18 > C_Lmax ~ 1.2.
  c.push_back({"f4", "ClClamp", V6(12000, 8300, 0.3, -0.5, 0.02, -20000), false, true});
  // Interceptor: Mach 0.8 at 6300 ft.
  c.push_back({"seed-interceptor", "ClimbLow", V6(16800, 6300, 0.2, -0.6, 0.05, -1100)});
  // Interceptor: Mach 1.8 at 42300 ft.
  c.push_back({"seed-interceptor", "ClimbHigh", V6(90600, 42300, 0.08, -0.5, -0.05, -2000)});
  // Interceptor: Mach 2.39 at 37300 ft, on the steep Mach-2.4 thrust fairing.
  c.push_back({"seed-interceptor", "MachFairing",
               V6(37300 + std::pow(2.39 * 968.08, 2) / (2 * kGravityFtPerS2), 37300, 0.001, -0.5,
                  0.01, -2800)});
  c.push_back({"seed-interceptor", "NearDash", Vec6::Zero(), true});
  c.push_back({"seed-interceptor", "ClClamp", V6(12000, 8300, -0.2, -0.5, 0.02, -20000), false,
               true});
  return c;
}

class DynamicsAtState : public ::testing::TestWithParam<StateCase> {
 protected:
  void SetUp() override {
    aircraft_ = &LoadAircraft(GetParam().aircraft);
    system_ = std::make_unique<StateEulerSystem>(*aircraft_);
    y_ = GetParam().y;
    if (GetParam().near_dash) {
      const absl::StatusOr<DashPoint> dash = FindDashPoint(*aircraft_);
      ASSERT_TRUE(dash.ok()) << "FindDashPoint(" << GetParam().aircraft
                             << ") failed, so the near-dash state cannot be built: "
                             << dash.status();
      // 200 ft of energy below, 150 ft above the dash altitude, slightly
      // climbing, costates 0.2% off the equilibrium.
      y_ << dash->energy_ft - 200.0, dash->altitude_ft + 150.0, 0.002, dash->lambda_e * 1.002,
          0.001, dash->lambda_gamma * 0.998;
    }
    ASSERT_TRUE(StateEulerSystem::Valid(y_));
    ASSERT_LT(y_[kLambdaE], 0.0);
    const FlightPoint<double> p = system_->Flight(y_[kEnergy], y_[kAltitude]);
    const double unclamped = y_[kLambdaGamma] * kGravityFtPerS2 /
                             (2.0 * p.k * y_[kLambdaE] * p.speed_ft_s * p.speed_ft_s);
    ASSERT_EQ(std::abs(unclamped) > p.cl_max, GetParam().expect_clamp)
        << "unclamped C_L " << unclamped << ", C_Lmax " << p.cl_max << ", Mach " << p.mach;
    // Size of H for relative comparisons.
    h_scale_ = std::max(std::abs(system_->Hamiltonian(y_)), p.speed_ft_s);
  }


  const Aircraft* aircraft_ = nullptr;
  std::unique_ptr<StateEulerSystem> system_;
  Vec6 y_;
  double h_scale_ = 1.0;
};

TEST_P(DynamicsAtState, RhsIsTheSymplecticGradientOfTheHamiltonian) {
  testing::ExpectRhsIsSymplecticGradient(*system_, y_, TypicalMagnitude(), kRelativeStep,
                                         kGradientTolerance, h_scale_);
}

TEST_P(DynamicsAtState, RhsAndJacobianRhsEqualsRhs) {
  testing::ExpectRhsAndJacobianRhsEqualsRhs(*system_, y_, 1e-14);
}

TEST_P(DynamicsAtState, JacobianMatchesCentralDifferencesOfRhs) {
  testing::ExpectJacobianMatchesCentralDifferences(*system_, y_, TypicalMagnitude(),
                                                   kRelativeStep, kJacobianRelTolerance,
                                                   kJacobianAbsTolerance);
}

TEST_P(DynamicsAtState, ClGradientMatchesCentralDifferencesOfCl) {
  const Vec6 grad = testing::ExpectClGradientMatchesCentralDifferences(
      *system_, y_, TypicalMagnitude(), kRelativeStep, kClGradientTolerance);
  if (GetParam().expect_clamp) {
    // C_L = +-C_Lmax(M(E, h)): no dependence on gamma or the costates.
    EXPECT_EQ(grad[kPathAngle], 0.0);
    EXPECT_EQ(grad[kLambdaE], 0.0);
    EXPECT_EQ(grad[kLambdaH], 0.0);
    EXPECT_EQ(grad[kLambdaGamma], 0.0);
  }
}

TEST_P(DynamicsAtState, ClMinimizesTheHamiltonianOverTheAdmissibleRange) {
  const FlightPoint<double> p = system_->Flight(y_[kEnergy], y_[kAltitude]);
  const double cl = system_->Cl(y_);
  ASSERT_LE(std::abs(cl), p.cl_max);
  double best_h = std::numeric_limits<double>::infinity(), best_cl = 0.0;
  for (int k = 0; k < kClScanPoints; ++k) {
    const double c = -p.cl_max + 2.0 * p.cl_max * k / (kClScanPoints - 1);
    const double h = system_->HamiltonianAt(y_.data(), p, c);
    if (h < best_h) {
      best_h = h;
      best_cl = c;
    }
  }
  const double spacing = 2.0 * p.cl_max / (kClScanPoints - 1);
  EXPECT_NEAR(cl, best_cl, spacing);
  EXPECT_LE(system_->HamiltonianAt(y_.data(), p, cl),
            best_h + kHamiltonianRoundingTolerance * h_scale_);
  EXPECT_NEAR(system_->Hamiltonian(y_), system_->HamiltonianAt(y_.data(), p, cl),
              kHamiltonianRoundingTolerance * h_scale_);
  if (GetParam().expect_clamp) {
    EXPECT_EQ(std::abs(cl), p.cl_max);
  }
}

TEST_P(DynamicsAtState, LoadFactorIsLiftOverWeight) {
  const FlightPoint<double> p = system_->Flight(y_[kEnergy], y_[kAltitude]);
  const double n =
      p.qbar_psf * aircraft_->wing_area_ft2() * system_->Cl(y_) / aircraft_->weight_lbf();
  EXPECT_NEAR(system_->LoadFactor(y_), n, kLoadFactorTolerance * std::max(1.0, std::abs(n)));
}

std::string CaseName(const ::testing::TestParamInfo<StateCase>& info) {
  std::string a = info.param.aircraft == "f4" ? "F4" : "SeedInterceptor";
  return a + info.param.name;
}

INSTANTIATE_TEST_SUITE_P(States, DynamicsAtState, ::testing::ValuesIn(Cases()), CaseName);

class DynamicsAtDash : public ::testing::TestWithParam<std::string> {};

TEST_P(DynamicsAtDash, EquilibriumCostatesMakeTheDashPointAnEquilibriumWithHEqualToMinusV) {
  const Aircraft& aircraft = LoadAircraft(GetParam());
  const absl::StatusOr<DashPoint> dash = FindDashPoint(aircraft);
  ASSERT_TRUE(dash.ok()) << dash.status();
  const StateEulerSystem system(aircraft);
  Vec6 y;
  y << dash->energy_ft, dash->altitude_ft, 0.0, dash->lambda_e, dash->lambda_h,
      dash->lambda_gamma;
  const Vec6 rhs = system.Rhs(y);
  const double rate = kGravityFtPerS2 / dash->speed_ft_s;  // natural rate [1/s]
  const Vec6 s = TypicalMagnitude();
  for (int i = 0; i < 6; ++i) {
    EXPECT_LE(std::abs(rhs[i]) / s[i], kEquilibriumTolerance * rate) << "component " << i;
  }
  EXPECT_NEAR(system.Hamiltonian(y), -dash->speed_ft_s,
              kDashHamiltonianTolerance * dash->speed_ft_s);
  EXPECT_NEAR(system.Cl(y), dash->cl, kDashHamiltonianTolerance * dash->cl);
  EXPECT_NEAR(system.LoadFactor(y), 1.0, kDashHamiltonianTolerance);
}

INSTANTIATE_TEST_SUITE_P(Aircraft, DynamicsAtDash, ::testing::Values("f4", "seed-interceptor"),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param == "f4" ? std::string("F4")
                                                     : std::string("SeedInterceptor");
                         });

}  // namespace
}  // namespace gtgen::core
