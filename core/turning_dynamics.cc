#include "core/turning_dynamics.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "core/integrator.h"

namespace gtgen::core {

namespace {
// As the shooting solver's arcs: more steps means the path left the smooth
// domain (a stall, lambda_E near 0).
constexpr long kMaxGroundTrackSteps = 50000;
}  // namespace

bool TurningSystem::Valid(const Vec8& y) {
  return y.allFinite() && y[kTurnEnergy] - y[kTurnAltitude] > 1.0 &&
         std::cos(y[kTurnPathAngle]) > kMinCosPathAngle;
}

Eigen::Vector2d TurningSystem::Lift(const Vec8& y) const {
  const FlightPoint<double> p = base_.Flight(y[kTurnEnergy], y[kTurnAltitude]);
  double u_v = 0.0, u_h = 0.0;
  OptimalLift(y.data(), p, &u_v, &u_h);
  return Eigen::Vector2d(u_v, u_h);
}

double TurningSystem::BankAngle(const Vec8& y) const {
  const Eigen::Vector2d u = Lift(y);
  return std::atan2(u[1], u[0]);
}

double TurningSystem::LoadFactor(const Vec8& y) const {
  const FlightPoint<double> p = base_.Flight(y[kTurnEnergy], y[kTurnAltitude]);
  double u_v = 0.0, u_h = 0.0;
  OptimalLift(y.data(), p, &u_v, &u_h);
  return p.qbar_psf * aircraft().wing_area_ft2() * std::hypot(u_v, u_h) / aircraft().weight_lbf();
}

Eigen::Matrix<double, 2, 8> TurningSystem::LiftJacobian(const Vec8& y) const {
  Ad1x8 ya[8];
  SeedGradient<8>(y, ya);
  const FlightPoint<Ad1x8> p = base_.Flight(ya[kTurnEnergy], ya[kTurnAltitude]);
  Ad1x8 u_v, u_h;
  OptimalLift(ya, p, &u_v, &u_h);
  Eigen::Matrix<double, 2, 8> out;
  out.row(0) = u_v.derivatives().transpose();
  out.row(1) = u_h.derivatives().transpose();
  return out;
}

Eigen::Vector2d TurningSystem::GroundVelocity(const Vec8& y) {
  const double v = std::sqrt(2.0 * kGravityFtPerS2 * (y[kTurnEnergy] - y[kTurnAltitude]));
  const double horizontal = v * std::cos(y[kTurnPathAngle]);
  return Eigen::Vector2d(horizontal * std::cos(y[kTurnHeading]),
                         horizontal * std::sin(y[kTurnHeading]));
}

// The flow from the templated Hamiltonian, as for every system (hamiltonian_flow.h).
Vec8 TurningSystem::Rhs(const Vec8& y) const { return HamiltonianRhs(*this, y); }

void TurningSystem::RhsAndJacobian(const Vec8& y, Vec8* rhs, Mat8* jacobian) const {
  HamiltonianRhsAndJacobian(*this, y, rhs, jacobian);
}

Vec8 TurningSystem::Embed(const Vec6& y, double chi_rad, double lambda_chi) {
  Vec8 out;
  out << y[kEnergy], y[kAltitude], y[kPathAngle], chi_rad, y[kLambdaE], y[kLambdaH],
      y[kLambdaGamma], lambda_chi;
  return out;
}

Vec6 TurningSystem::SymmetricPart(const Vec8& y) {
  Vec6 out;
  out << y[kTurnEnergy], y[kTurnAltitude], y[kTurnPathAngle], y[kTurnLambdaE], y[kTurnLambdaH],
      y[kTurnLambdaGamma];
  return out;
}

Vec8 TurningSystem::Scale(const Vec6& symmetric, double chi_rad, double lambda_chi) {
  return Embed(symmetric, chi_rad, lambda_chi);
}

absl::StatusOr<TurningSample> IntegrateWithGroundTrack(const TurningSystem& system, double t0_s,
                                                       const Vec8& y0, double t1_s, double rtol,
                                                       const Vec8& scale,
                                                       std::vector<TurningSample>* samples) {
  constexpr int N = TurningSystem::kDim;
  constexpr int kX = N, kY = N + 1;  // the quadratures' slots
  if (!TurningSystem::Valid(y0)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("turning system: initial vector outside the valid domain (E - h = %.6g "
                        "ft, gamma = %.6g rad)",
                        y0[kTurnEnergy] - y0[kTurnAltitude], y0[kTurnPathAngle]));
  }
  const TurningSystem* sys = &system;
  auto rhs = [sys](double, const double* y, double* ydot) -> int {
    Eigen::Map<const Vec8> yv(y);
    if (!TurningSystem::Valid(yv)) return 1;
    // lambda_E >= 0: u would maximize H (as the shooting solver, stop).
    if (!(y[kTurnLambdaE] < 0.0)) return -1;
    Eigen::Map<Vec8> out(ydot);
    out = sys->Rhs(yv);
    const Eigen::Vector2d ground = TurningSystem::GroundVelocity(yv);
    ydot[kX] = ground[0];
    ydot[kY] = ground[1];
    return out.allFinite() ? 0 : 1;
  };
  auto jac = [sys](double, const double* y, double* j) -> int {
    Eigen::Map<const Vec8> yv(y);
    if (!TurningSystem::Valid(yv)) return 1;
    Vec8 f;
    Mat8 m;
    sys->RhsAndJacobian(yv, &f, &m);
    Eigen::Map<Eigen::Matrix<double, N + 2, N + 2>> out(j);
    out.setZero();
    out.topLeftCorner<N, N>() = m;
    const double v = std::sqrt(2.0 * kGravityFtPerS2 * (y[kTurnEnergy] - y[kTurnAltitude]));
    const double cg = std::cos(y[kTurnPathAngle]), sg = std::sin(y[kTurnPathAngle]);
    const double cc = std::cos(y[kTurnHeading]), sc = std::sin(y[kTurnHeading]);
    const double dv_de = kGravityFtPerS2 / v;  // dV/dE = -dV/dh
    out(kX, kTurnEnergy) = dv_de * cg * cc;
    out(kX, kTurnAltitude) = -dv_de * cg * cc;
    out(kX, kTurnPathAngle) = -v * sg * cc;
    out(kX, kTurnHeading) = -v * cg * sc;
    out(kY, kTurnEnergy) = dv_de * cg * sc;
    out(kY, kTurnAltitude) = -dv_de * cg * sc;
    out(kY, kTurnPathAngle) = -v * sg * sc;
    out(kY, kTurnHeading) = v * cg * cc;
    return m.allFinite() ? 0 : 1;
  };
  IntegratorOptions io;
  io.rtol = rtol;
  io.atol.resize(N + 2);
  for (int i = 0; i < N; ++i) io.atol[i] = rtol * scale[i];
  io.atol[kX] = io.atol[kY] = rtol * 1e5;
  io.max_steps = kMaxGroundTrackSteps;
  auto integrator = OdeIntegrator::Create(N + 2, rhs, jac, io);
  if (!integrator.ok()) return integrator.status();
  Eigen::VectorXd start(N + 2), end;
  start.head<N>() = y0;
  start[kX] = start[kY] = 0.0;
  std::vector<std::pair<double, Eigen::VectorXd>> steps;
  absl::Status st =
      (*integrator)->Integrate(t0_s, start, t1_s, &end, nullptr, nullptr, samples ? &steps : nullptr);
  if (!st.ok()) return st;
  auto sample = [](double t, const Eigen::VectorXd& v) {
    TurningSample s;
    s.t_s = t;
    s.y = v.head<N>();
    s.x_ft = v[kX];
    s.y_ft = v[kY];
    return s;
  };
  if (samples) {
    samples->clear();
    for (const auto& [t, v] : steps) samples->push_back(sample(t, v));
  }
  return sample(t1_s, end);
}

}  // namespace gtgen::core
