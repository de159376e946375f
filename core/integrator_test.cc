// Tests of the CVODES wrapper (core/integrator.h):
//  - the linear system y' = A y (A constant, 3x3, eigenvalues -0.3 +- 1.0i
//    and -0.1) with the exact solution y(t) = exp(A (t - t0)) y0 and the
//    sensitivity matrix S(t) = exp(A (t - t0)) S0, forward and backward in
//    time, with recorded samples, and repeated calls on one instance;
//  - argument and RHS errors;
//  - the F-4 state-Euler system through ShootingSolver::IntegrateArc: the 6x6
//    forward-sensitivity matrix of a 10-s arc near the dash point against
//    central differences of integrated end states.
#include "core/integrator.h"

#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <unsupported/Eigen/MatrixFunctions>

#include "absl/status/status.h"
#include "core/aircraft.h"
#include "core/dynamics.h"
#include "core/envelope.h"
#include "core/nominal.h"
#include "core/shooting.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace gtgen::core {
namespace {

using ::testing::HasSubstr;

// Linear system: integration tolerances ...
constexpr double kLinearRtol = 1e-10;
constexpr double kLinearAtol = 1e-12;
// ... and the allowed global error of states and sensitivities, relative to
// the largest component: global error of a variable-order Adams method is a
// small multiple of rtol over a few time constants (observed ~1e-10).
constexpr double kLinearTolerance = 100.0 * kLinearRtol;
// Integration interval of the linear system [s].
constexpr double kLinearT0 = 0.0;
constexpr double kLinearT1 = 5.0;
// Repeated integrations on one instance agree to this (relative): CVODES is
// deterministic, so only the re-initialization could differ.
constexpr double kRepeatTolerance = 1e-14;
// The RHS fails (returns -1) beyond this time [s] in the error test.
constexpr double kFailAfter_s = 0.5;
// F-4 arc: length [s] and central-difference step relative to the shooting
// scale of each component; the quotient's truncation is ~1e-7 relative at
// this step and integration noise (rtol 1e-11 / step) ~1e-6 of the scale.
constexpr double kArcLength_s = 10.0;
constexpr double kArcRelativeStep = 1e-5;
// Sensitivity entries (scaled: diag(1/s) Phi diag(s)) vs the quotients:
// relative to the entry (observed <= 4e-7) ...
constexpr double kArcSensitivityRelTolerance = 1e-5;
// ... plus this fraction of the largest scaled entry.
constexpr double kArcSensitivityAbsTolerance = 1e-6;

Eigen::Matrix3d LinearA() {
  Eigen::Matrix3d a;
  a << -0.3, 1.0, 0.2,  //
      -1.0, -0.3, 0.0,  //
      0.0, 0.0, -0.1;
  return a;
}

std::unique_ptr<OdeIntegrator> MakeLinear(int sensitivities) {
  const Eigen::Matrix3d a = LinearA();
  IntegratorOptions options;
  options.rtol = kLinearRtol;
  options.atol.assign(3, kLinearAtol);
  options.sensitivities = sensitivities;
  auto rhs = [a](double, const double* y, double* ydot) {
    Eigen::Map<Eigen::Vector3d> out(ydot);
    out = a * Eigen::Map<const Eigen::Vector3d>(y);
    return 0;
  };
  auto jac = [a](double, const double*, double* j) {
    Eigen::Map<Eigen::Matrix3d> out(j);
    out = a;  // column-major
    return 0;
  };
  absl::StatusOr<std::unique_ptr<OdeIntegrator>> integrator =
      OdeIntegrator::Create(3, rhs, jac, options);
  EXPECT_TRUE(integrator.ok()) << integrator.status();
  return integrator.ok() ? std::move(*integrator) : nullptr;
}

Eigen::VectorXd LinearY0() {
  Eigen::VectorXd y0(3);
  y0 << 1.0, -0.5, 2.0;
  return y0;
}

Eigen::MatrixXd Exact(double t0, double t1) {
  const Eigen::Matrix3d m = (LinearA() * (t1 - t0)).exp();
  return m;
}

void ExpectNearRelative(const Eigen::MatrixXd& actual, const Eigen::MatrixXd& expected,
                        double tolerance, const std::string& what) {
  ASSERT_EQ(actual.rows(), expected.rows()) << what;
  ASSERT_EQ(actual.cols(), expected.cols()) << what;
  const double size = expected.cwiseAbs().maxCoeff();
  for (int i = 0; i < actual.rows(); ++i) {
    for (int j = 0; j < actual.cols(); ++j) {
      EXPECT_NEAR(actual(i, j), expected(i, j), tolerance * size)
          << what << " (" << i << ", " << j << ")";
    }
  }
}

TEST(OdeIntegrator, LinearSystemStateMatchesMatrixExponential) {
  std::unique_ptr<OdeIntegrator> integrator = MakeLinear(0);
  ASSERT_NE(integrator, nullptr);
  Eigen::VectorXd y1;
  ASSERT_TRUE(integrator->Integrate(kLinearT0, LinearY0(), kLinearT1, &y1).ok());
  ExpectNearRelative(y1, Exact(kLinearT0, kLinearT1) * LinearY0(), kLinearTolerance, "y(t1)");
  EXPECT_GT(integrator->stats().steps, 0);
  EXPECT_GT(integrator->stats().rhs_evaluations, 0);
}

TEST(OdeIntegrator, LinearSystemSensitivityMatrixMatchesMatrixExponential) {
  std::unique_ptr<OdeIntegrator> integrator = MakeLinear(3);
  ASSERT_NE(integrator, nullptr);
  const Eigen::MatrixXd s0 = Eigen::MatrixXd::Identity(3, 3);
  Eigen::VectorXd y1;
  Eigen::MatrixXd s1;
  ASSERT_TRUE(integrator->Integrate(kLinearT0, LinearY0(), kLinearT1, &y1, &s0, &s1).ok());
  ExpectNearRelative(y1, Exact(kLinearT0, kLinearT1) * LinearY0(), kLinearTolerance, "y(t1)");
  ExpectNearRelative(s1, Exact(kLinearT0, kLinearT1), kLinearTolerance, "S(t1)");
}

TEST(OdeIntegrator, SensitivityOfAGeneralInitialMatrixIsPropagatedLinearly) {
  std::unique_ptr<OdeIntegrator> integrator = MakeLinear(3);
  ASSERT_NE(integrator, nullptr);
  Eigen::MatrixXd s0(3, 3);
  s0 << 2.0, 0.1, -1.0,  //
      0.0, 1.0, 0.5,     //
      -0.3, 0.0, 3.0;
  Eigen::VectorXd y1;
  Eigen::MatrixXd s1;
  ASSERT_TRUE(integrator->Integrate(kLinearT0, LinearY0(), kLinearT1, &y1, &s0, &s1).ok());
  ExpectNearRelative(s1, Exact(kLinearT0, kLinearT1) * s0, kLinearTolerance, "S(t1)");
}

TEST(OdeIntegrator, BackwardIntegrationMatchesMatrixExponential) {
  std::unique_ptr<OdeIntegrator> integrator = MakeLinear(3);
  ASSERT_NE(integrator, nullptr);
  // From y(t1) back to t0: the initial vector is recovered.
  const Eigen::VectorXd y_t1 = Exact(kLinearT0, kLinearT1) * LinearY0();
  const Eigen::MatrixXd s0 = Eigen::MatrixXd::Identity(3, 3);
  Eigen::VectorXd y0;
  Eigen::MatrixXd s1;
  ASSERT_TRUE(integrator->Integrate(kLinearT1, y_t1, kLinearT0, &y0, &s0, &s1).ok());
  ExpectNearRelative(y0, LinearY0(), kLinearTolerance, "y(t0)");
  ExpectNearRelative(s1, Exact(kLinearT1, kLinearT0), kLinearTolerance, "S(t0)");
}

void ExpectSamplesInOrderOnTheExactSolution(
    double t0, double t1, const Eigen::VectorXd& y0, const Eigen::VectorXd& y1,
    const std::vector<std::pair<double, Eigen::VectorXd>>& samples) {
  ASSERT_GE(samples.size(), 3u);
  EXPECT_EQ(samples.front().first, t0);
  EXPECT_EQ(samples.front().second, y0);
  EXPECT_EQ(samples.back().first, t1);
  EXPECT_EQ(samples.back().second, y1);
  const double direction = t1 > t0 ? 1.0 : -1.0;
  for (size_t k = 1; k < samples.size(); ++k) {
    EXPECT_GT(direction * (samples[k].first - samples[k - 1].first), 0.0) << "sample " << k;
    ExpectNearRelative(samples[k].second, Exact(t0, samples[k].first) * y0, kLinearTolerance,
                       "sample " + std::to_string(k));
  }
}

TEST(OdeIntegrator, SamplesAreRecordedInTimeOrderFromT0ToT1) {
  std::unique_ptr<OdeIntegrator> integrator = MakeLinear(0);
  ASSERT_NE(integrator, nullptr);
  std::vector<std::pair<double, Eigen::VectorXd>> samples;
  Eigen::VectorXd y1;
  ASSERT_TRUE(integrator
                  ->Integrate(kLinearT0, LinearY0(), kLinearT1, &y1, nullptr, nullptr, &samples)
                  .ok());
  ExpectSamplesInOrderOnTheExactSolution(kLinearT0, kLinearT1, LinearY0(), y1, samples);
}

TEST(OdeIntegrator, BackwardSamplesAreRecordedInDecreasingTime) {
  std::unique_ptr<OdeIntegrator> integrator = MakeLinear(0);
  ASSERT_NE(integrator, nullptr);
  std::vector<std::pair<double, Eigen::VectorXd>> samples;
  Eigen::VectorXd y1;
  ASSERT_TRUE(integrator
                  ->Integrate(kLinearT1, LinearY0(), kLinearT0, &y1, nullptr, nullptr, &samples)
                  .ok());
  ExpectSamplesInOrderOnTheExactSolution(kLinearT1, kLinearT0, LinearY0(), y1, samples);
}

TEST(OdeIntegrator, RepeatedCallsWithAndWithoutSensitivitiesGiveTheSameResults) {
  std::unique_ptr<OdeIntegrator> integrator = MakeLinear(3);
  ASSERT_NE(integrator, nullptr);
  const Eigen::MatrixXd s0 = Eigen::MatrixXd::Identity(3, 3);
  Eigen::VectorXd y_a, y_b, y_c, y_plain;
  Eigen::MatrixXd s_a, s_c;
  ASSERT_TRUE(integrator->Integrate(kLinearT0, LinearY0(), kLinearT1, &y_a, &s0, &s_a).ok());
  ASSERT_TRUE(integrator->Integrate(kLinearT0, LinearY0(), kLinearT1, &y_b).ok());
  ASSERT_TRUE(integrator->Integrate(kLinearT0, LinearY0(), kLinearT1, &y_c, &s0, &s_c).ok());
  ExpectNearRelative(y_c, y_a, kRepeatTolerance, "y, third call vs first");
  ExpectNearRelative(s_c, s_a, kRepeatTolerance, "S, third call vs first");
  // Without sensitivities the error control differs, not the answer.
  ExpectNearRelative(y_b, Exact(kLinearT0, kLinearT1) * LinearY0(), kLinearTolerance, "y");
  // A fresh instance without sensitivities reproduces the plain call.
  std::unique_ptr<OdeIntegrator> plain = MakeLinear(0);
  ASSERT_NE(plain, nullptr);
  ASSERT_TRUE(plain->Integrate(kLinearT0, LinearY0(), kLinearT1, &y_plain).ok());
  ExpectNearRelative(y_b, y_plain, kRepeatTolerance, "y, second call vs fresh instance");
}

TEST(OdeIntegrator, AtolOfTheWrongSizeIsInvalidArgument) {
  IntegratorOptions options;
  options.atol.assign(2, 1e-12);
  auto rhs = [](double, const double*, double* ydot) {
    ydot[0] = ydot[1] = ydot[2] = 0.0;
    return 0;
  };
  auto jac = [](double, const double*, double* j) {
    for (int i = 0; i < 9; ++i) j[i] = 0.0;
    return 0;
  };
  absl::StatusOr<std::unique_ptr<OdeIntegrator>> integrator =
      OdeIntegrator::Create(3, rhs, jac, options);
  ASSERT_FALSE(integrator.ok());
  EXPECT_EQ(integrator.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(integrator.status().message()), HasSubstr("atol"));
}

TEST(OdeIntegrator, MissingJacobianIsInvalidArgument) {
  IntegratorOptions options;
  options.atol.assign(1, 1e-12);
  auto rhs = [](double, const double*, double* ydot) {
    ydot[0] = 0.0;
    return 0;
  };
  absl::StatusOr<std::unique_ptr<OdeIntegrator>> integrator =
      OdeIntegrator::Create(1, rhs, nullptr, options);
  ASSERT_FALSE(integrator.ok());
  EXPECT_EQ(integrator.status().code(), absl::StatusCode::kInvalidArgument);
}

// The time printed after "t = " in a status message, or NaN.
double TimeInMessage(const std::string& message) {
  const size_t at = message.find("t = ");
  if (at == std::string::npos) return std::nan("");
  return std::strtod(message.c_str() + at + 4, nullptr);
}

TEST(OdeIntegrator, RhsFailureIsInternalErrorNamingCVodeAndTheTime) {
  const Eigen::Matrix3d a = LinearA();
  IntegratorOptions options;
  options.rtol = kLinearRtol;
  options.atol.assign(3, kLinearAtol);
  auto rhs = [a](double t, const double* y, double* ydot) {
    if (t > kFailAfter_s) return -1;
    Eigen::Map<Eigen::Vector3d> out(ydot);
    out = a * Eigen::Map<const Eigen::Vector3d>(y);
    return 0;
  };
  auto jac = [a](double, const double*, double* j) {
    Eigen::Map<Eigen::Matrix3d> out(j);
    out = a;
    return 0;
  };
  absl::StatusOr<std::unique_ptr<OdeIntegrator>> integrator =
      OdeIntegrator::Create(3, rhs, jac, options);
  ASSERT_TRUE(integrator.ok()) << integrator.status();
  Eigen::VectorXd y1;
  const absl::Status status = (*integrator)->Integrate(kLinearT0, LinearY0(), kLinearT1, &y1);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.code(), absl::StatusCode::kInternal);
  const std::string message(status.message());
  EXPECT_THAT(message, HasSubstr("CVode"));
  // The time of the last successful step: past t0, not past the failure.
  const double t = TimeInMessage(message);
  EXPECT_GT(t, kLinearT0) << message;
  EXPECT_LE(t, kFailAfter_s) << message;
}

TEST(OdeIntegrator, RhsFailingAtTheFirstCallIsInternalErrorAtT0) {
  IntegratorOptions options;
  options.atol.assign(1, 1e-12);
  auto rhs = [](double, const double*, double*) { return -1; };
  auto jac = [](double, const double*, double* j) {
    j[0] = 0.0;
    return 0;
  };
  absl::StatusOr<std::unique_ptr<OdeIntegrator>> integrator =
      OdeIntegrator::Create(1, rhs, jac, options);
  ASSERT_TRUE(integrator.ok()) << integrator.status();
  Eigen::VectorXd y0(1), y1;
  y0 << 1.0;
  const absl::Status status = (*integrator)->Integrate(2.0, y0, 3.0, &y1);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.code(), absl::StatusCode::kInternal);
  const std::string message(status.message());
  EXPECT_THAT(message, HasSubstr("CVode"));
  EXPECT_EQ(TimeInMessage(message), 2.0) << message;
}

// The F-4 state-Euler system: forward sensitivities of a 10-s arc from a state
// near the dash point against central differences of the end state.
TEST(OdeIntegrator, StateEulerArcSensitivityMatchesCentralDifferencesOfEndStates) {
  const absl::StatusOr<Aircraft> aircraft = Aircraft::Load("f4");
  ASSERT_TRUE(aircraft.ok()) << aircraft.status();
  const absl::StatusOr<DashPoint> dash = FindDashPoint(*aircraft);
  ASSERT_TRUE(dash.ok()) << dash.status();
  const StateEulerSystem system(*aircraft);
  ShootingOptions options;
  options.scale = ShootingScale(*dash);
  absl::StatusOr<std::unique_ptr<ShootingSolver>> solver = ShootingSolver::Create(system, options);
  ASSERT_TRUE(solver.ok()) << solver.status();
  // 300 ft of energy and 200 ft of altitude below the dash point, slightly
  // climbing, costates 0.1% off the equilibrium.
  Vec6 y0;
  y0 << dash->energy_ft - 300.0, dash->altitude_ft - 200.0, 0.005, dash->lambda_e * 1.001, 5e-4,
      dash->lambda_gamma * 0.999;
  Vec6 y1;
  Mat6 phi;
  ASSERT_TRUE((*solver)->IntegrateArc(0.0, y0, kArcLength_s, &y1, &phi).ok());
  const Vec6& s = options.scale;
  Mat6 phi_fd;
  for (int j = 0; j < 6; ++j) {
    const Vec6 d = Vec6::Unit(j) * kArcRelativeStep * s[j];
    Vec6 plus, minus;
    ASSERT_TRUE((*solver)->IntegrateArc(0.0, Vec6(y0 + d), kArcLength_s, &plus, nullptr).ok());
    ASSERT_TRUE((*solver)->IntegrateArc(0.0, Vec6(y0 - d), kArcLength_s, &minus, nullptr).ok());
    phi_fd.col(j) = (plus - minus) / (2.0 * d[j]);
  }
  const Mat6 scaled = s.cwiseInverse().asDiagonal() * phi * s.asDiagonal();
  const Mat6 scaled_fd = s.cwiseInverse().asDiagonal() * phi_fd * s.asDiagonal();
  const double largest = scaled.cwiseAbs().maxCoeff();
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR(scaled(i, j), scaled_fd(i, j),
                  kArcSensitivityRelTolerance * std::abs(scaled(i, j)) +
                      kArcSensitivityAbsTolerance * largest)
          << "d y_" << i << "(t1) / d y_" << j << "(t0)";
    }
  }
  // Without sensitivities the end state is the same to integration accuracy.
  Vec6 y1_plain;
  ASSERT_TRUE((*solver)->IntegrateArc(0.0, y0, kArcLength_s, &y1_plain, nullptr).ok());
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(y1_plain[i], y1[i], 100.0 * options.rtol * s[i]) << "component " << i;
  }
}

}  // namespace
}  // namespace gtgen::core
