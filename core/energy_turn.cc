#include "core/energy_turn.h"

#include <cmath>
#include <limits>
#include <vector>

#include "absl/strings/str_format.h"

namespace gtgen::core {

namespace {

// The speed below which the model is not evaluated: E - h > kMinEnergyMarginFt
// (V > 8 ft/s), as TurningSystem's valid domain.
constexpr double kMinEnergyMarginFt = 1.0;
constexpr double kGoldenFraction = 0.38196601125010515;  // (3 - sqrt(5)) / 2

}  // namespace

double ReducedHamiltonian(const TurningSystem& system, double energy_ft, double altitude_ft,
                          double chi_rad, double lambda_e, double lambda_chi, double* u_h) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (!(energy_ft - altitude_ft > kMinEnergyMarginFt) || !(lambda_e < 0.0)) return kInf;
  const FlightPoint<double> p = system.symmetric().Flight(energy_ft, altitude_ft);
  const Aircraft& ac = system.aircraft();
  const double u_v = ac.weight_lbf() / (p.qbar_psf * ac.wing_area_ft2());  // level flight
  const double bound = system.LiftBound(p);
  if (!(u_v < bound)) return kInf;
  double uh = UnconstrainedCl(lambda_e, lambda_chi, p);
  const double uh_max = std::sqrt(bound * bound - u_v * u_v);
  if (std::abs(uh) > uh_max) uh = std::copysign(uh_max, uh);
  if (u_h != nullptr) *u_h = uh;
  Vec8 y = Vec8::Zero();
  y[kTurnEnergy] = energy_ft;
  y[kTurnAltitude] = altitude_ft;
  y[kTurnHeading] = chi_rad;
  y[kTurnLambdaE] = lambda_e;
  y[kTurnLambdaChi] = lambda_chi;
  return system.HamiltonianAt(y.data(), p, u_v, uh);
}

absl::StatusOr<EnergyTurnPoint> EnergyTurnAltitude(const TurningSystem& system, double energy_ft,
                                                   double chi_rad, double lambda_e,
                                                   double lambda_chi, double near_altitude_ft) {
  auto f = [&](double h) {
    return ReducedHamiltonian(system, energy_ft, h, chi_rad, lambda_e, lambda_chi);
  };
  const double top = energy_ft - kMinEnergyMarginFt;
  const double lo = std::max(0.0, near_altitude_ft - kEnergyTurnScanHalfWidthFt);
  const double hi = std::min(top, near_altitude_ft + kEnergyTurnScanHalfWidthFt);
  std::vector<double> hs, fs;
  for (double h = lo; h <= hi; h += kEnergyTurnScanStepFt) {
    hs.push_back(h);
    fs.push_back(f(h));
  }
  // The sampled local minimum nearest near_altitude_ft: an interior one, or
  // the ground (h = 0, where H_r rises from it: lift-off).
  int best = -1;
  const bool ground = lo == 0.0 && hs.size() > 1 && std::isfinite(fs[0]) && fs[0] <= fs[1];
  if (ground) best = 0;
  for (size_t i = 1; i + 1 < hs.size(); ++i) {
    if (std::isfinite(fs[i]) && fs[i] <= fs[i - 1] && fs[i] <= fs[i + 1] &&
        (best < 0 || std::abs(hs[i] - near_altitude_ft) < std::abs(hs[best] - near_altitude_ft))) {
      best = static_cast<int>(i);
    }
  }
  if (best < 0) {
    return absl::NotFoundError(absl::StrFormat(
        "energy-turn altitude: no local minimum of the reduced Hamiltonian at E = %.6g ft "
        "within [%.6g, %.6g] ft (lambda_E %.6g, lambda_chi %.6g ft/rad)",
        energy_ft, lo, hi, lambda_e, lambda_chi));
  }
  EnergyTurnPoint out;
  if (best == 0) {
    out.reduced_hamiltonian = ReducedHamiltonian(system, energy_ft, 0.0, chi_rad, lambda_e,
                                                 lambda_chi, &out.u_h);
    return out;
  }
  // Golden section on [h_{best-1}, h_{best+1}].
  double a = hs[best - 1], b = hs[best + 1];
  double x1 = a + kGoldenFraction * (b - a), x2 = b - kGoldenFraction * (b - a);
  double f1 = f(x1), f2 = f(x2);
  while (b - a > kEnergyTurnAltitudeToleranceFt) {
    if (f1 <= f2) {
      b = x2;
      x2 = x1;
      f2 = f1;
      x1 = a + kGoldenFraction * (b - a);
      f1 = f(x1);
    } else {
      a = x1;
      x1 = x2;
      f1 = f2;
      x2 = b - kGoldenFraction * (b - a);
      f2 = f(x2);
    }
  }
  out.altitude_ft = 0.5 * (a + b);
  out.reduced_hamiltonian =
      ReducedHamiltonian(system, energy_ft, out.altitude_ft, chi_rad, lambda_e, lambda_chi, &out.u_h);
  return out;
}

}  // namespace gtgen::core
