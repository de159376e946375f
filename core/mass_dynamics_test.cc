// Tests of the variable-mass state-Euler system (VariableMassSystem in
// core/dynamics.h) on the built-in aircraft "f4" (Isp = 1600 s): the AD
// right-hand side against central differences of the Hamiltonian, the AD
// Jacobian against central differences of the right-hand side, the C_L
// gradient against central differences of C_L, dW/dt = -phi T / Isp, the
// consistency with the constant-weight system (StateEulerSystem) of an
// aircraft whose weight is the state's W, Valid(), and the conversions
// between the 8- and the 6-vector layouts.
//
// As in dynamics_test.cc, finite differences are taken in scaled coordinates:
// component j is stepped by kRelativeStep * TypicalMagnitude()[j] (E, h ~ 1e4
// ft, gamma ~ 0.1 rad, W ~ 1e4 lbf, lambda_E ~ 0.5, lambda_h ~ 0.1,
// lambda_gamma ~ 1000 ft/rad, lambda_W ~ 0.1 ft/lbf), and errors are compared
// in the same scaled coordinates. The test states sit away from the spline
// knots of the atmosphere (every 1000 ft), the thrust lattice (every 5000 ft,
// every 0.2 in Mach) and the aerodynamic tables (Mach 0.4, 0.8, 0.9, 1.0, ...,
// all on a 0.1 grid), and well below the Mach-1.8 thrust fairing: at a knot the
// third derivative of a cubic spline jumps and a central quotient of the
// Jacobian is only O(step) accurate there. The fixture checks these distances.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/dynamics.h"
#include "core/units.h"
#include "tests/testing/flow_checks.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace gtgen::core {
namespace {

// Central-difference step, relative to each component's typical magnitude:
// truncation (step^2 ~ 1e-10) and rounding (1e-16 / step ~ 1e-11) both small.
constexpr double kRelativeStep = 1e-5;
// Rhs vs the symplectic gradient of H by central differences, per scaled
// component, relative to the size of H (max(|H|, V)); same bound as
// dynamics_test.cc; observed <= 2.4e-10.
constexpr double kGradientTolerance = 1e-6;
// Jacobian vs central differences of Rhs, per scaled entry: relative to the
// entry (observed <= 6e-9, 6e-8 with C_L clamped, over the entries above 1e-6
// of the largest) ...
constexpr double kJacobianRelTolerance = 1e-5;
// ... plus this fraction of the largest scaled entry (entries that are zero or
// 1e9 times smaller than the largest are only checked to rounding).
constexpr double kJacobianAbsTolerance = 1e-9;
// ClGradient vs central differences of Cl, per scaled component, relative to
// max(|C_L|, largest scaled component): truncation + rounding as above;
// observed <= 5.3e-10.
constexpr double kClGradientTolerance = 1e-6;
// Quantities computed by the same formulas in a different order (or through a
// different AD type): rounding only, relative to the quantity (observed: 0 or
// one ulp), or to the size of H for a difference of two Hamiltonians
// (observed <= 1e-16).
constexpr double kRoundingTolerance = 1e-14;
// The variable-mass system at phi = 0 and W = the aircraft's weight vs the
// constant-weight system: the same terms, but W enters as an AD variable
// (its zero derivative parts are added in) and the sums may be ordered
// differently; relative to the component, with a floor of this fraction of the
// size of H in scaled coordinates for components that cancel to near zero.
// Observed <= 3.3e-16 relative (Rhs) and <= 1.9e-15 (Jacobian entries).
constexpr double kConsistencyTolerance = 1e-12;
// Minimum distances of a test state from the spline knots (see the header).
constexpr double kMinAltitudeKnotDistanceFt = 100.0;
constexpr double kMinMachKnotDistance = 0.02;
constexpr double kMaxMach = 1.7;  // the f4 thrust fairing is at Mach 1.8, gain 150
constexpr double kF4SpecificImpulseS = 1600.0;
// The shift of dlambda_E/dt (dlambda_h/dt) by fuel flow against lambda_W phi
// (dT/dE) / Isp with dT/dE (dT/dh) by a central difference of the thrust with
// the step above, relative to the shift: truncation ~1e-10, plus the rounding
// of the difference of two rates, ~1e-17 / |shift| with |shift| >= 3.5e-6 here;
// observed <= 2.8e-10.
constexpr double kThrustShiftTolerance = 1e-7;

// Typical magnitude of each component of y (E, h [ft], gamma [rad], W [lbf],
// lambda_E, lambda_h, lambda_gamma [ft/rad], lambda_W [ft/lbf]).
Vec8 TypicalMagnitude() {
  Vec8 s;
  s << 1e4, 1e4, 0.1, 1e4, 0.5, 0.1, 1000.0, 0.1;
  return s;
}

const Aircraft& F4() {
  static const Aircraft* f4 = new Aircraft(*Aircraft::Load("f4"));
  return *f4;
}

// The f4 with another weight_lb in its aircraft.json (cached per weight; the
// tests run in one thread).
const Aircraft& F4WithWeight(double weight_lbf) {
  static auto* cache = new std::map<double, std::unique_ptr<Aircraft>>();
  std::unique_ptr<Aircraft>& entry = (*cache)[weight_lbf];
  if (entry == nullptr) {
    const absl::StatusOr<AircraftDocument> document = Aircraft::BuiltinDocument("f4");
    EXPECT_TRUE(document.ok()) << document.status();
    AircraftDocument modified = *document;
    nlohmann::json json = nlohmann::json::parse(modified.json);
    json["weight_lb"] = weight_lbf;
    modified.json = json.dump();
    const absl::StatusOr<Aircraft> aircraft = Aircraft::FromDocument(modified);
    EXPECT_TRUE(aircraft.ok()) << aircraft.status();
    entry = std::make_unique<Aircraft>(*aircraft);
  }
  return *entry;
}

struct StateCase {
  std::string name;
  Vec8 y;
  bool expect_clamp = false;       // |lambda_gamma g / (2 K lambda_E V^2)| > C_Lmax
  double fuel_flow_factor = 1.0;   // phi
};

void PrintTo(const StateCase& c, std::ostream* os) { *os << c.name; }

Vec8 V8(double e, double h, double gamma, double w, double lambda_e, double lambda_h,
        double lambda_gamma, double lambda_w) {
  Vec8 y;
  y << e, h, gamma, w, lambda_e, lambda_h, lambda_gamma, lambda_w;
  return y;
}

std::vector<StateCase> Cases() {
  std::vector<StateCase> c;
  // Mach 0.73 at 5300 ft, climbing at 0.15 rad, nearly full weight, C_L ~ 0.36.
  c.push_back({"ClimbLow", V8(15300, 5300, 0.15, 41500, -0.6, 0.1, -1100, 0.3)});
  // Mach 0.86 at 12700 ft, descending slightly, small lambda_W.
  c.push_back({"SmallLambdaW", V8(25600, 12700, -0.05, 39800, -1.0, 0.08, -1200, 0.01)});
  // Mach 0.95 at 17600 ft (transonic drag rise).
  c.push_back({"Transonic", V8(32960, 17600, 0.08, 37500, -0.8, 0.12, -900, 0.05)});
  // Mach 1.06 at 27300 ft with half the fuel flow (phi = 0.5).
  c.push_back({"HalfFuelFlow", V8(45000, 27300, 0.12, 35200, -0.7, 0.1, -700, 0.2), false, 0.5});
  // Mach 1.25 at 35400 ft, lambda_gamma > 0, so C_L < 0 (push-over), light.
  c.push_back({"ClimbHigh", V8(58300, 35400, 0.05, 33000, -0.5, 0.1, 300, 1.0)});
  // Mach 0.45 at 8300 ft: unclamped C_L ~ 4.5 > C_Lmax ~ 1.2.
  c.push_back({"ClClamp", V8(12000, 8300, 0.3, 30500, -0.5, 0.02, -5000, 0.5), true});
  return c;
}

double DistanceToGrid(double x, double spacing) {
  const double r = std::fmod(std::abs(x), spacing);
  return std::min(r, spacing - r);
}

class MassDynamicsAtState : public ::testing::TestWithParam<StateCase> {
 protected:
  void SetUp() override {
    system_ = std::make_unique<VariableMassSystem>(F4(), GetParam().fuel_flow_factor);
    y_ = GetParam().y;
    ASSERT_EQ(F4().specific_impulse_s(), kF4SpecificImpulseS);
    ASSERT_TRUE(VariableMassSystem::Valid(y_));
    ASSERT_LT(y_[kMassLambdaE], 0.0);
    const FlightPoint<double> p =
        system_->constant_weight().Flight(y_[kMassEnergy], y_[kMassAltitude]);
    ASSERT_GE(DistanceToGrid(y_[kMassAltitude], 1000.0), kMinAltitudeKnotDistanceFt);
    ASSERT_GE(DistanceToGrid(p.mach, 0.1), kMinMachKnotDistance) << "Mach " << p.mach;
    ASSERT_LE(p.mach, kMaxMach);
    const double unclamped = y_[kMassLambdaGamma] * kGravityFtPerS2 /
                             (2.0 * p.k * y_[kMassLambdaE] * p.speed_ft_s * p.speed_ft_s);
    ASSERT_EQ(std::abs(unclamped) > p.cl_max, GetParam().expect_clamp)
        << "unclamped C_L " << unclamped << ", C_Lmax " << p.cl_max << ", Mach " << p.mach;
    h_scale_ = std::max(std::abs(system_->Hamiltonian(y_)), p.speed_ft_s);
  }


  std::unique_ptr<VariableMassSystem> system_;
  Vec8 y_;
  double h_scale_ = 1.0;
};

TEST_P(MassDynamicsAtState, RhsIsTheSymplecticGradientOfTheHamiltonian) {
  testing::ExpectRhsIsSymplecticGradient(*system_, y_, TypicalMagnitude(), kRelativeStep,
                                         kGradientTolerance, h_scale_);
}

TEST_P(MassDynamicsAtState, RhsAndJacobianRhsEqualsRhs) {
  testing::ExpectRhsAndJacobianRhsEqualsRhs(*system_, y_, kRoundingTolerance);
}

TEST_P(MassDynamicsAtState, JacobianMatchesCentralDifferencesOfRhs) {
  const Mat8 jac = testing::ExpectJacobianMatchesCentralDifferences(
      *system_, y_, TypicalMagnitude(), kRelativeStep, kJacobianRelTolerance,
      kJacobianAbsTolerance);
  // The Hamiltonian is linear in lambda_W, and the fuel-flow term does not
  // depend on W: d(dW/dt)/d(W, lambda_W) = 0 exactly.
  EXPECT_EQ(jac(kMassWeight, kMassWeight), 0.0);
  EXPECT_EQ(jac(kMassWeight, kMassLambdaW), 0.0);
  EXPECT_EQ(jac(kMassWeight, kMassPathAngle), 0.0);
}

TEST_P(MassDynamicsAtState, ClGradientMatchesCentralDifferencesOfCl) {
  const Vec8 grad = testing::ExpectClGradientMatchesCentralDifferences(
      *system_, y_, TypicalMagnitude(), kRelativeStep, kClGradientTolerance);
  // W cancels in dH/dC_L = 0, and lambda_W does not enter.
  EXPECT_EQ(grad[kMassWeight], 0.0);
  EXPECT_EQ(grad[kMassLambdaW], 0.0);
  if (GetParam().expect_clamp) {
    // C_L = +-C_Lmax(M(E, h)): no dependence on gamma or the costates.
    EXPECT_EQ(grad[kMassPathAngle], 0.0);
    EXPECT_EQ(grad[kMassLambdaE], 0.0);
    EXPECT_EQ(grad[kMassLambdaH], 0.0);
    EXPECT_EQ(grad[kMassLambdaGamma], 0.0);
    const FlightPoint<double> p =
        system_->constant_weight().Flight(y_[kMassEnergy], y_[kMassAltitude]);
    EXPECT_EQ(std::abs(system_->Cl(y_)), p.cl_max);
  }
}

TEST_P(MassDynamicsAtState, WeightRateIsMinusPhiThrustOverIsp) {
  const FlightPoint<double> p =
      system_->constant_weight().Flight(y_[kMassEnergy], y_[kMassAltitude]);
  const double expected = -GetParam().fuel_flow_factor * p.thrust_lbf / kF4SpecificImpulseS;
  ASSERT_LT(expected, 0.0);
  EXPECT_NEAR(system_->WeightRate(y_), expected, kRoundingTolerance * std::abs(expected));
  EXPECT_NEAR(system_->Rhs(y_)[kMassWeight], expected, kRoundingTolerance * std::abs(expected));
}

TEST_P(MassDynamicsAtState, ClAndLoadFactorUseTheStateWeight) {
  const StateEulerSystem& base = system_->constant_weight();
  const FlightPoint<double> p = base.Flight(y_[kMassEnergy], y_[kMassAltitude]);
  const Vec6 y6 = VariableMassSystem::ConstantWeightPart(y_);
  // C_L does not depend on W: the same as the constant-weight system's.
  EXPECT_EQ(system_->Cl(y_), base.Cl(y6));
  const double n = p.qbar_psf * F4().wing_area_ft2() * system_->Cl(y_) / y_[kMassWeight];
  EXPECT_NEAR(system_->LoadFactor(y_), n, kRoundingTolerance * std::max(1.0, std::abs(n)));
}

// The system at phi = 0 and W = the weight of the aircraft is the
// constant-weight system of that aircraft; lambda_W rides along.
TEST_P(MassDynamicsAtState, WithoutFuelFlowEqualsTheConstantWeightSystem) {
  const double w = y_[kMassWeight];
  const Aircraft& aircraft = F4WithWeight(w);
  ASSERT_EQ(aircraft.weight_lbf(), w);
  const StateEulerSystem base(aircraft);
  const VariableMassSystem frozen(aircraft, 0.0);
  const Vec8 s = TypicalMagnitude();
  const Vec6 y6 = VariableMassSystem::ConstantWeightPart(y_);
  const Vec8 rhs8 = frozen.Rhs(y_);
  const Vec6 rhs6 = base.Rhs(y6);
  constexpr int kSix[6] = {kMassEnergy,  kMassAltitude,   kMassPathAngle,
                           kMassLambdaE, kMassLambdaH, kMassLambdaGamma};
  // Component `slot` is a derivative of H with respect to y_k, k = slot +- 4:
  // its natural size is h_scale_ / s[k] (the floor).
  for (int i = 0; i < 6; ++i) {
    const int slot = kSix[i];
    const int k = slot < 4 ? slot + 4 : slot - 4;
    EXPECT_NEAR(rhs8[slot], rhs6[i],
                kConsistencyTolerance * (std::abs(rhs6[i]) + h_scale_ / s[k]))
        << "component " << i;
  }
  EXPECT_EQ(rhs8[kMassWeight], 0.0);
  EXPECT_EQ(frozen.WeightRate(y_), 0.0);
  const double h6 = base.Hamiltonian(y6);
  EXPECT_NEAR(frozen.Hamiltonian(y_), h6, kRoundingTolerance * std::abs(h6));
  EXPECT_EQ(frozen.Cl(y_), base.Cl(y6));
  const double n6 = base.LoadFactor(y6);
  EXPECT_NEAR(frozen.LoadFactor(y_), n6, kRoundingTolerance * std::max(1.0, std::abs(n6)));

  // The Jacobian's (x, lambda) block is the constant-weight Jacobian too.
  Vec8 r8;
  Mat8 j8;
  frozen.RhsAndJacobian(y_, &r8, &j8);
  Vec6 r6;
  Mat6 j6;
  base.RhsAndJacobian(y6, &r6, &j6);
  const double largest = (s.cwiseInverse().asDiagonal() * j8 * s.asDiagonal()).cwiseAbs().maxCoeff();
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR(j8(kSix[i], kSix[j]) * s[kSix[j]] / s[kSix[i]],
                  j6(i, j) * s[kSix[j]] / s[kSix[i]],
                  kConsistencyTolerance * (std::abs(j6(i, j) * s[kSix[j]] / s[kSix[i]]) + largest))
          << "entry (" << i << ", " << j << ")";
    }
  }
  // Without fuel flow nothing depends on lambda_W.
  for (int i = 0; i < 8; ++i) EXPECT_EQ(j8(i, kMassLambdaW), 0.0) << "row " << i;
}

// With fuel flow, the x-rates other than dW/dt are those of phi = 0; the
// costate rates differ by the derivatives of lambda_W phi T / Isp, which
// depends on E and h through T, and not on gamma or W.
TEST_P(MassDynamicsAtState, FuelFlowChangesOnlyTheThrustCostateTerms) {
  const double phi = GetParam().fuel_flow_factor;
  const VariableMassSystem frozen(F4(), 0.0);
  const StateEulerSystem& base = system_->constant_weight();
  const double isp = kF4SpecificImpulseS;
  for (const double lambda_w : {y_[kMassLambdaW], 0.0}) {
    SCOPED_TRACE(lambda_w);
    Vec8 y = y_;
    y[kMassLambdaW] = lambda_w;
    const Vec8 with = system_->Rhs(y);
    const Vec8 without = frozen.Rhs(y);
    // dE/dt, dh/dt, dgamma/dt: lambda_W phi T / Isp has no costate but lambda_W.
    EXPECT_EQ(with[kMassEnergy], without[kMassEnergy]);
    EXPECT_EQ(with[kMassAltitude], without[kMassAltitude]);
    EXPECT_EQ(with[kMassPathAngle], without[kMassPathAngle]);
    EXPECT_EQ(without[kMassWeight], 0.0);
    EXPECT_LT(with[kMassWeight], 0.0);
    // dlambda_gamma/dt and dlambda_W/dt: T depends on neither gamma nor W.
    EXPECT_DOUBLE_EQ(with[kMassLambdaGamma], without[kMassLambdaGamma]);
    EXPECT_DOUBLE_EQ(with[kMassLambdaW], without[kMassLambdaW]);
    // H differs by -lambda_W phi T / Isp.
    const FlightPoint<double> p = base.Flight(y[kMassEnergy], y[kMassAltitude]);
    EXPECT_NEAR(system_->Hamiltonian(y) - frozen.Hamiltonian(y),
                -lambda_w * phi * p.thrust_lbf / isp, kRoundingTolerance * h_scale_);
    if (lambda_w == 0.0) {
      EXPECT_DOUBLE_EQ(with[kMassLambdaE], without[kMassLambdaE]);
      EXPECT_DOUBLE_EQ(with[kMassLambdaH], without[kMassLambdaH]);
      continue;
    }
    // dlambda_E/dt = -dH/dE picks up +lambda_W phi (dT/dE) / Isp, and
    // dlambda_h/dt picks up +lambda_W phi (dT/dh) / Isp (dT/dh at fixed E also
    // through V and the Mach number); dT by central differences.
    const double de = kRelativeStep * TypicalMagnitude()[kMassEnergy];
    const double dh = kRelativeStep * TypicalMagnitude()[kMassAltitude];
    const double dt_de = (base.Flight(y[kMassEnergy] + de, y[kMassAltitude]).thrust_lbf -
                          base.Flight(y[kMassEnergy] - de, y[kMassAltitude]).thrust_lbf) /
                         (2.0 * de);
    const double dt_dh = (base.Flight(y[kMassEnergy], y[kMassAltitude] + dh).thrust_lbf -
                          base.Flight(y[kMassEnergy], y[kMassAltitude] - dh).thrust_lbf) /
                         (2.0 * dh);
    ASSERT_NE(dt_de, 0.0);
    EXPECT_NE(with[kMassLambdaE], without[kMassLambdaE]);
    EXPECT_NE(with[kMassLambdaH], without[kMassLambdaH]);
    const double shift_e = lambda_w * phi * dt_de / isp;
    const double shift_h = lambda_w * phi * dt_dh / isp;
    EXPECT_NEAR(with[kMassLambdaE] - without[kMassLambdaE], shift_e,
                kThrustShiftTolerance * std::abs(shift_e));
    EXPECT_NEAR(with[kMassLambdaH] - without[kMassLambdaH], shift_h,
                kThrustShiftTolerance * std::abs(shift_h));
  }
}

std::string CaseName(const ::testing::TestParamInfo<StateCase>& info) { return info.param.name; }

INSTANTIATE_TEST_SUITE_P(States, MassDynamicsAtState, ::testing::ValuesIn(Cases()), CaseName);

Vec8 NormalState() { return V8(15300, 5300, 0.15, 41500, -0.6, 0.1, -1100, 0.3); }

TEST(VariableMassSystemValid, NormalStateIsValid) {
  EXPECT_TRUE(VariableMassSystem::Valid(NormalState()));
  Vec8 y = NormalState();
  y[kMassWeight] = 1e-3;  // tiny but positive
  EXPECT_TRUE(VariableMassSystem::Valid(y));
  y = NormalState();
  y[kMassAltitude] = y[kMassEnergy] - 1.001;
  EXPECT_TRUE(VariableMassSystem::Valid(y));
}

TEST(VariableMassSystemValid, NonPositiveWeightIsInvalid) {
  for (const double w : {0.0, -0.0, -1.0, -42000.0}) {
    Vec8 y = NormalState();
    y[kMassWeight] = w;
    EXPECT_FALSE(VariableMassSystem::Valid(y)) << "W = " << w;
  }
}

TEST(VariableMassSystemValid, NoKineticEnergyIsInvalid) {
  for (const double e_minus_h : {1.0, 0.5, 0.0, -100.0}) {
    Vec8 y = NormalState();
    y[kMassEnergy] = y[kMassAltitude] + e_minus_h;
    EXPECT_FALSE(VariableMassSystem::Valid(y)) << "E - h = " << e_minus_h;
  }
}

TEST(VariableMassSystemValid, NonFiniteComponentIsInvalid) {
  for (int i = 0; i < 8; ++i) {
    for (const double bad : {std::numeric_limits<double>::quiet_NaN(),
                             std::numeric_limits<double>::infinity()}) {
      Vec8 y = NormalState();
      y[i] = bad;
      EXPECT_FALSE(VariableMassSystem::Valid(y)) << "component " << i << " = " << bad;
    }
  }
}

TEST(VariableMassSystemLayout, WithWeightAndConstantWeightPartRoundTrip) {
  const Vec8 y = V8(32960, 17600, 0.08, 37500, -0.8, 0.12, -900, 0.05);
  const Vec6 y6 = VariableMassSystem::ConstantWeightPart(y);
  EXPECT_EQ(y6[kEnergy], y[kMassEnergy]);
  EXPECT_EQ(y6[kAltitude], y[kMassAltitude]);
  EXPECT_EQ(y6[kPathAngle], y[kMassPathAngle]);
  EXPECT_EQ(y6[kLambdaE], y[kMassLambdaE]);
  EXPECT_EQ(y6[kLambdaH], y[kMassLambdaH]);
  EXPECT_EQ(y6[kLambdaGamma], y[kMassLambdaGamma]);
  EXPECT_EQ(VariableMassSystem::WithWeight(y6, y[kMassWeight], y[kMassLambdaW]), y);

  Vec6 x;
  x << 60000, 35400, 0.05, -0.5, -0.1, 300;
  const Vec8 x8 = VariableMassSystem::WithWeight(x, 33000, 0.7);
  EXPECT_EQ(x8[kMassWeight], 33000);
  EXPECT_EQ(x8[kMassLambdaW], 0.7);
  EXPECT_EQ(VariableMassSystem::ConstantWeightPart(x8), x);
}

TEST(VariableMassSystemLayout, Accessors) {
  const VariableMassSystem system(F4());
  EXPECT_EQ(system.fuel_flow_factor(), 1.0);
  EXPECT_EQ(&system.aircraft(), &F4());
  EXPECT_EQ(&system.constant_weight().aircraft(), &F4());
  EXPECT_EQ(VariableMassSystem::kTerminalIndex[3], kMassLambdaW);
  EXPECT_EQ(VariableMassSystem::kLambdaEIndex, kMassLambdaE);
}

}  // namespace
}  // namespace gtgen::core
