// Tests of the 3-D state-Euler system (core/turning_dynamics.h) on the F-4
// with a load limit: the AD right-hand side against central differences of
// the Hamiltonian, the AD Jacobian against central differences of the
// right-hand side, the lift Jacobian against central differences of the lift
// vector, the closed-form lift vector against a brute-force minimization of H
// over the disk |u| <= C_b -- off the bound, on the C_Lmax bound and on the
// load-limit bound --; the embedding of the symmetric system at zero heading
// (bit for bit); and the first integrals H and lambda_chi + y along a short
// integration with the ground track as quadratures.
//
// As in dynamics_test.cc, finite differences are taken in scaled coordinates
// (component j stepped by kRelativeStep * TypicalMagnitude()[j]) and the test
// states sit away from the spline knots of the atmosphere (every 1000 ft) and
// of the thrust lattice (every 5000 ft).
#include "core/turning_dynamics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/dynamics.h"
#include "core/units.h"
#include "gtest/gtest.h"

namespace gtgen::core {
namespace {

// The F-4's load limit (data/f4/aircraft.json), set here explicitly so that
// these tests do not depend on the file.
constexpr double kLoadLimit = 7.0;
// Central-difference step relative to each component's typical magnitude.
constexpr double kRelativeStep = 1e-5;
// Rhs vs the symplectic gradient of H by central differences, per scaled
// component, relative to max(|H|, V) (the tolerance of dynamics_test.cc).
constexpr double kGradientTolerance = 1e-6;
// Jacobian vs central differences of Rhs, per scaled entry: relative to the
// entry plus this fraction of the largest scaled entry (dynamics_test.cc).
constexpr double kJacobianRelTolerance = 1e-5;
constexpr double kJacobianAbsTolerance = 1e-9;
// LiftJacobian vs central differences of Lift, per scaled component,
// relative to max(C_b, largest scaled component).
constexpr double kLiftJacobianTolerance = 1e-6;
// Brute-force minimization of H over the disk: a polar grid of
// kScanRadii x kScanAngles points; the closed form must be within one grid
// cell of the best grid point and no worse than it but for rounding.
constexpr int kScanRadii = 400;
constexpr int kScanAngles = 1440;
constexpr double kHamiltonianRoundingTolerance = 1e-13;  // relative to max(|H|, V)
// On a bound |u| = C_b up to rounding.
constexpr double kBoundTolerance = 1e-14;  // relative
// First integrals along kFirstIntegralSpan_s of integration at
// kIntegrationRtol: drift relative to max(|H|, V) for H and to the size of
// lambda_chi and y for lambda_chi + y.
constexpr double kFirstIntegralSpan_s = 2.0;  // lambda_E of ClMaxBound reaches 0 at 2.5 s
constexpr double kIntegrationRtol = 1e-11;
constexpr double kFirstIntegralTolerance = 1e-8;

// Typical magnitude of each component of y (E, h [ft], gamma, chi [rad],
// lambda_E, lambda_h, lambda_gamma, lambda_chi [ft/rad]).
Vec8 TypicalMagnitude() {
  Vec8 s;
  s << 1e4, 1e4, 0.1, 0.3, 0.5, 0.1, 1000.0, 1000.0;
  return s;
}

const Aircraft& F4WithLoadLimit() {
  static const Aircraft* f4 = [] {
    AircraftLimits limits = Aircraft::Load("f4")->limits();
    limits.max_load_factor = kLoadLimit;
    return new Aircraft(Aircraft::Load("f4")->WithLimits(limits));
  }();
  return *f4;
}

const Aircraft& F4WithoutLoadLimit() {
  static const Aircraft* f4 = [] {
    AircraftLimits limits = Aircraft::Load("f4")->limits();
    limits.max_load_factor = 0.0;
    return new Aircraft(Aircraft::Load("f4")->WithLimits(limits));
  }();
  return *f4;
}

enum class Regime { kOffBound, kClMaxBound, kLoadBound };

// A test state: the flight state, lambda_E, lambda_h and the wanted
// unconstrained lift vector u° (lambda_gamma and lambda_chi follow from it).
struct TurnCase {
  std::string name;
  double energy_ft, altitude_ft, gamma_rad, chi_rad, lambda_e, lambda_h;
  double u_v, u_h;  // unconstrained minimizer u°
  Regime regime;
};

void PrintTo(const TurnCase& c, std::ostream* os) { *os << c.name; }

std::vector<TurnCase> Cases() {
  std::vector<TurnCase> c;
  // Mach 0.73 at 5300 ft climbing, turning right: C_L 0.36 of C_b 0.85 (the
  // load limit 7 W / (q S) is below C_Lmax 1.2 here).
  c.push_back({"OffBoundLow", 15300, 5300, 0.15, -0.3, -0.6, 0.05, 0.3, 0.2, Regime::kOffBound});
  // Mach 1.3 at 35400 ft, push-over (u_v < 0) while turning.
  c.push_back({"OffBoundHigh", 60000, 35400, 0.05, 0.5, -0.5, -0.1, -0.1, 0.15, Regime::kOffBound});
  // The same low point asking for |u°| = 1.28: the load limit binds.
  c.push_back({"LoadBound", 15300, 5300, 0.15, -0.3, -0.6, 0.05, 1.0, 0.8, Regime::kLoadBound});
  // Mostly horizontal lift on the load limit (the other branch of the
  // projection).
  c.push_back({"LoadBoundKnifeEdge", 15300, 5300, -0.1, 0.4, -0.6, 0.05, 0.3, -1.6,
               Regime::kLoadBound});
  // Mach 0.45 at 8300 ft (q = 220 psf: 7 W / (q S) = 2.5 > C_Lmax 1.2).
  c.push_back({"ClMaxBound", 12000, 8300, 0.3, -0.6, -0.5, 0.02, 3.0, -2.0, Regime::kClMaxBound});
  c.push_back({"ClMaxBoundKnifeEdge", 12000, 8300, 0.2, 0.2, -0.5, 0.02, -0.4, 3.0,
               Regime::kClMaxBound});
  return c;
}

// y of a case: lambda_gamma and lambda_chi from u° by the min-H formulas.
Vec8 StateOf(const TurningSystem& system, const TurnCase& c) {
  Vec8 y;
  y << c.energy_ft, c.altitude_ft, c.gamma_rad, c.chi_rad, c.lambda_e, c.lambda_h, 0.0, 0.0;
  const FlightPoint<double> p = system.symmetric().Flight(c.energy_ft, c.altitude_ft);
  const double factor = 2.0 * p.k * c.lambda_e * p.speed_ft_s * p.speed_ft_s / kGravityFtPerS2;
  y[kTurnLambdaGamma] = c.u_v * factor;
  y[kTurnLambdaChi] = c.u_h * factor * std::cos(c.gamma_rad);
  return y;
}

class TurningAtState : public ::testing::TestWithParam<TurnCase> {
 protected:
  void SetUp() override {
    system_ = std::make_unique<TurningSystem>(F4WithLoadLimit());
    y_ = StateOf(*system_, GetParam());
    ASSERT_TRUE(TurningSystem::Valid(y_));
    p_ = system_->symmetric().Flight(y_[kTurnEnergy], y_[kTurnAltitude]);
    bound_ = system_->LiftBound(p_);
    const double load = kLoadLimit * F4WithLoadLimit().weight_lbf() /
                        (p_.qbar_psf * F4WithLoadLimit().wing_area_ft2());
    const double unconstrained = std::hypot(GetParam().u_v, GetParam().u_h);
    switch (GetParam().regime) {
      case Regime::kOffBound:
        ASSERT_LT(unconstrained, 0.9 * bound_);
        break;
      case Regime::kClMaxBound:
        ASSERT_LT(p_.cl_max, 0.9 * load) << "the load limit must not bind here";
        ASSERT_GT(unconstrained, 1.1 * bound_);
        break;
      case Regime::kLoadBound:
        ASSERT_LT(load, 0.9 * p_.cl_max) << "the load limit must bind here";
        ASSERT_GT(unconstrained, 1.1 * bound_);
        break;
    }
    h_scale_ = std::max(std::abs(system_->Hamiltonian(y_)), p_.speed_ft_s);
  }

  Vec8 Step(int j) const { return Vec8::Unit(j) * kRelativeStep * TypicalMagnitude()[j]; }

  std::unique_ptr<TurningSystem> system_;
  Vec8 y_;
  FlightPoint<double> p_;
  double bound_ = 0.0;
  double h_scale_ = 1.0;
};

TEST_P(TurningAtState, LiftVectorIsOnTheRightBound) {
  const Eigen::Vector2d u = system_->Lift(y_);
  const double c_l = system_->Cl(y_);
  EXPECT_EQ(c_l, u.norm());
  // The direction of u° is kept (radial projection), so is the bank angle.
  EXPECT_NEAR(system_->BankAngle(y_), std::atan2(GetParam().u_h, GetParam().u_v), 1e-12);
  switch (GetParam().regime) {
    case Regime::kOffBound:
      EXPECT_NEAR(u[0], GetParam().u_v, 1e-12);
      EXPECT_NEAR(u[1], GetParam().u_h, 1e-12);
      break;
    case Regime::kClMaxBound:
      EXPECT_NEAR(c_l, p_.cl_max, kBoundTolerance * p_.cl_max);
      break;
    case Regime::kLoadBound:
      EXPECT_NEAR(system_->LoadFactor(y_), kLoadLimit, kBoundTolerance * kLoadLimit);
      break;
  }
}

TEST_P(TurningAtState, RhsIsTheSymplecticGradientOfTheHamiltonian) {
  const Vec8 s = TypicalMagnitude();
  Vec8 grad_fd;
  for (int j = 0; j < 8; ++j) {
    const Vec8 d = Step(j);
    grad_fd[j] = (system_->Hamiltonian(Vec8(y_ + d)) - system_->Hamiltonian(Vec8(y_ - d))) /
                 (2.0 * d[j]);
  }
  Vec8 expected;
  expected.head<4>() = grad_fd.tail<4>();
  expected.tail<4>() = -grad_fd.head<4>();
  const Vec8 rhs = system_->Rhs(y_);
  for (int i = 0; i < 8; ++i) {
    const int k = i < 4 ? i + 4 : i - 4;
    EXPECT_NEAR(rhs[i] * s[k], expected[i] * s[k], kGradientTolerance * h_scale_)
        << "component " << i << " (dH/dy_" << k << ")";
  }
}

TEST_P(TurningAtState, RhsAndJacobianRhsEqualsRhs) {
  Vec8 rhs;
  Mat8 jac;
  system_->RhsAndJacobian(y_, &rhs, &jac);
  const Vec8 rhs1 = system_->Rhs(y_);
  for (int i = 0; i < 8; ++i) {
    EXPECT_NEAR(rhs[i], rhs1[i], 1e-14 * (std::abs(rhs1[i]) + 1e-300)) << "component " << i;
  }
}

TEST_P(TurningAtState, JacobianMatchesCentralDifferencesOfRhs) {
  const Vec8 s = TypicalMagnitude();
  Vec8 rhs;
  Mat8 jac;
  system_->RhsAndJacobian(y_, &rhs, &jac);
  Mat8 jac_fd;
  for (int j = 0; j < 8; ++j) {
    const Vec8 d = Step(j);
    jac_fd.col(j) = (system_->Rhs(Vec8(y_ + d)) - system_->Rhs(Vec8(y_ - d))) / (2.0 * d[j]);
  }
  const Mat8 scaled = s.cwiseInverse().asDiagonal() * jac * s.asDiagonal();
  const Mat8 scaled_fd = s.cwiseInverse().asDiagonal() * jac_fd * s.asDiagonal();
  const double largest = scaled.cwiseAbs().maxCoeff();
  ASSERT_GT(largest, 0.0);
  for (int i = 0; i < 8; ++i) {
    for (int j = 0; j < 8; ++j) {
      EXPECT_NEAR(scaled(i, j), scaled_fd(i, j),
                  kJacobianRelTolerance * std::abs(scaled(i, j)) + kJacobianAbsTolerance * largest)
          << "entry (" << i << ", " << j << ")";
    }
  }
}

TEST_P(TurningAtState, LiftJacobianMatchesCentralDifferencesOfLift) {
  const Vec8 s = TypicalMagnitude();
  const Eigen::Matrix<double, 2, 8> jac = system_->LiftJacobian(y_);
  Eigen::Matrix<double, 2, 8> jac_fd;
  for (int j = 0; j < 8; ++j) {
    const Vec8 d = Step(j);
    jac_fd.col(j) = (system_->Lift(Vec8(y_ + d)) - system_->Lift(Vec8(y_ - d))) / (2.0 * d[j]);
  }
  const Eigen::Matrix<double, 2, 8> scaled = jac * s.asDiagonal();
  const Eigen::Matrix<double, 2, 8> scaled_fd = jac_fd * s.asDiagonal();
  const double size = std::max(bound_, scaled.cwiseAbs().maxCoeff());
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 8; ++j) {
      EXPECT_NEAR(scaled(i, j), scaled_fd(i, j), kLiftJacobianTolerance * size)
          << "d u_" << (i == 0 ? "v" : "h") << " / d y_" << j;
    }
  }
  if (GetParam().regime != Regime::kOffBound) {
    // On the bound |u| = C_b(E, h): d|u|/dy is dC_b/dy, zero for gamma and
    // the costates (radial projection: only the direction follows lambda).
    const Eigen::Vector2d u = system_->Lift(y_);
    const Eigen::Matrix<double, 1, 8> dnorm = u.transpose() * jac / u.norm();
    for (int j : {kTurnPathAngle, kTurnHeading, kTurnLambdaE, kTurnLambdaH, kTurnLambdaGamma,
                  kTurnLambdaChi}) {
      EXPECT_NEAR(dnorm[j] * s[j], 0.0, 1e-12 * bound_) << "d|u|/dy_" << j;
    }
  }
}

TEST_P(TurningAtState, LiftVectorMinimizesTheHamiltonianOverTheDisk) {
  const Eigen::Vector2d u = system_->Lift(y_);
  ASSERT_LE(u.norm(), bound_ * (1.0 + kBoundTolerance));
  double best_h = std::numeric_limits<double>::infinity();
  Eigen::Vector2d best_u = Eigen::Vector2d::Zero();
  for (int i = 0; i <= kScanRadii; ++i) {
    const double r = bound_ * i / kScanRadii;
    for (int k = 0; k < kScanAngles; ++k) {
      const double mu = 2.0 * kPi * k / kScanAngles;
      const double uv = r * std::cos(mu), uh = r * std::sin(mu);
      const double h = system_->HamiltonianAt(y_.data(), p_, uv, uh);
      if (h < best_h) {
        best_h = h;
        best_u = Eigen::Vector2d(uv, uh);
      }
    }
  }
  const double cell = std::max(bound_ / kScanRadii, bound_ * 2.0 * kPi / kScanAngles);
  EXPECT_LE((u - best_u).norm(), 2.0 * cell) << "closed form " << u.transpose() << ", scan "
                                             << best_u.transpose();
  EXPECT_LE(system_->HamiltonianAt(y_.data(), p_, u[0], u[1]),
            best_h + kHamiltonianRoundingTolerance * h_scale_);
  EXPECT_EQ(system_->Hamiltonian(y_), system_->HamiltonianAt(y_.data(), p_, u[0], u[1]));
}

// At zero heading (chi = lambda_chi = 0) the first six components are the
// symmetric system's, bit for bit, wherever the load limit does not bind
// (with it: the symmetric system has none, so compare with the aircraft
// without it); the lateral pair stays at rest and is decoupled.
TEST_P(TurningAtState, ZeroHeadingEmbedsTheSymmetricSystemExactly) {
  const bool load_binds = GetParam().regime == Regime::kLoadBound;
  const TurningSystem turning(load_binds ? F4WithoutLoadLimit() : F4WithLoadLimit());
  const StateEulerSystem symmetric(F4WithLoadLimit());
  const Vec6 y6 = TurningSystem::SymmetricPart(y_);
  const Vec8 y8 = TurningSystem::Embed(y6);
  EXPECT_EQ(turning.Hamiltonian(y8), symmetric.Hamiltonian(y6));
  EXPECT_EQ(turning.Lift(y8)[0], symmetric.Cl(y6));
  EXPECT_EQ(turning.Lift(y8)[1], 0.0);
  const Vec8 rhs8 = turning.Rhs(y8);
  const Vec6 rhs6 = symmetric.Rhs(y6);
  EXPECT_EQ(TurningSystem::SymmetricPart(rhs8), rhs6);
  EXPECT_EQ(rhs8[kTurnHeading], 0.0);
  EXPECT_EQ(rhs8[kTurnLambdaChi], 0.0);
  Vec8 f8;
  Mat8 j8;
  turning.RhsAndJacobian(y8, &f8, &j8);
  Vec6 f6;
  Mat6 j6;
  symmetric.RhsAndJacobian(y6, &f6, &j6);
  EXPECT_EQ(TurningSystem::SymmetricPart(f8), f6);
  constexpr int kSym[6] = {kTurnEnergy,  kTurnAltitude, kTurnPathAngle,
                           kTurnLambdaE, kTurnLambdaH,  kTurnLambdaGamma};
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      EXPECT_EQ(j8(kSym[i], kSym[j]), j6(i, j)) << "entry (" << i << ", " << j << ")";
    }
    for (int lateral : {kTurnHeading, kTurnLambdaChi}) {
      EXPECT_EQ(j8(kSym[i], lateral), 0.0) << "coupling " << i << " <- " << lateral;
      EXPECT_EQ(j8(lateral, kSym[i]), 0.0) << "coupling " << lateral << " <- " << i;
    }
  }
}

TEST_P(TurningAtState, HamiltonianAndLambdaChiPlusCrossRangeAreFirstIntegrals) {
  std::vector<TurningSample> samples;
  const absl::StatusOr<TurningSample> end = IntegrateWithGroundTrack(
      *system_, 0.0, y_, kFirstIntegralSpan_s, kIntegrationRtol, TypicalMagnitude(), &samples);
  ASSERT_TRUE(end.ok()) << end.status();
  ASSERT_GT(samples.size(), 10u);
  const double h0 = system_->Hamiltonian(y_);
  const double c0 = y_[kTurnLambdaChi];
  double size_c = std::abs(c0), drift_h = 0.0, drift_c = 0.0;
  for (const TurningSample& s : samples) {
    size_c = std::max({size_c, std::abs(s.y[kTurnLambdaChi]), std::abs(s.y_ft)});
    drift_h = std::max(drift_h, std::abs(system_->Hamiltonian(s.y) - h0));
    drift_c = std::max(drift_c, std::abs(s.y[kTurnLambdaChi] + s.y_ft - c0));
  }
  // The state must really turn and move sideways for the check to mean much.
  EXPECT_GT(std::abs(end->y[kTurnHeading] - y_[kTurnHeading]), 1e-3);
  EXPECT_GT(std::abs(end->y_ft), 100.0);
  EXPECT_LE(drift_h, kFirstIntegralTolerance * h_scale_) << "H drift " << drift_h;
  EXPECT_LE(drift_c, kFirstIntegralTolerance * size_c)
      << "lambda_chi + y drift " << drift_c << " of " << size_c;
  std::printf("[ %s ] %zu steps over %.1f s: H drift %.2e (rel %.2e), lambda_chi + y drift %.2e "
              "ft of %.3g ft (rel %.2e)\n",
              GetParam().name.c_str(), samples.size(), kFirstIntegralSpan_s, drift_h,
              drift_h / h_scale_, drift_c, size_c, drift_c / size_c);
}

INSTANTIATE_TEST_SUITE_P(States, TurningAtState, ::testing::ValuesIn(Cases()),
                         [](const ::testing::TestParamInfo<TurnCase>& info) {
                           return info.param.name;
                         });

TEST(TurningSystem, NoLoadLimitWithoutTheField) {
  EXPECT_EQ(TurningSystem(F4WithoutLoadLimit()).max_load_factor(), 0.0);
  const TurningSystem system(F4WithoutLoadLimit());
  // At the load-bound case's point the bound is C_Lmax again.
  const FlightPoint<double> p = system.symmetric().Flight(15300.0, 5300.0);
  EXPECT_EQ(system.LiftBound(p), p.cl_max);
}

TEST(TurningSystem, ValidDomain) {
  Vec8 y = StateOf(TurningSystem(F4WithLoadLimit()), Cases()[0]);
  EXPECT_TRUE(TurningSystem::Valid(y));
  Vec8 bad = y;
  bad[kTurnAltitude] = bad[kTurnEnergy];  // V = 0
  EXPECT_FALSE(TurningSystem::Valid(bad));
  bad = y;
  bad[kTurnPathAngle] = 0.5 * kPi - 0.01;  // cos(gamma) < kMinCosPathAngle
  EXPECT_FALSE(TurningSystem::Valid(bad));
  bad = y;
  bad[kTurnLambdaChi] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(TurningSystem::Valid(bad));
}

}  // namespace
}  // namespace gtgen::core
