#include "core/envelope.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "absl/strings/str_format.h"
#include "core/atmosphere.h"
#include "core/dynamics.h"

namespace gtgen::core {

namespace {

using Grad2 = Eigen::Vector2d;
using A1 = Eigen::AutoDiffScalar<Grad2>;
using A2 = Eigen::AutoDiffScalar<Eigen::Matrix<A1, 2, 1>>;

// T - D [lbf] in level flight (L = W) at speed v [ft/s], altitude h [ft].
template <typename T>
T ExcessThrust(const Aircraft& ac, const T& v, const T& h) {
  using std::exp;
  const Atmosphere& atm = Atmosphere::Standard1976();
  const T rho = exp(atm.LnDensity(h));
  const T a = atm.SpeedOfSound(h);
  const T mach = v / a;
  const T q = 0.5 * rho * v * v;
  const T cl = ac.weight_lbf() / (q * ac.wing_area_ft2());
  const T drag = q * ac.wing_area_ft2() * (ac.Cd0(mach) + ac.InducedDragFactor(mach) * cl * cl);
  return ac.Thrust(mach, h, rho, a) - drag;
}

}  // namespace

double StallSpeedFtS(const Aircraft& ac, double h) {
  const Atmosphere& atm = Atmosphere::Standard1976();
  const double rho = std::exp(atm.LnDensity(h));
  const double a = atm.SpeedOfSound(h);
  double v = 300.0;
  for (int i = 0; i < 60; ++i) {  // fixed point: C_Lmax depends on Mach
    const double v_new =
        std::sqrt(2.0 * ac.weight_lbf() / (rho * ac.wing_area_ft2() * ac.ClMax(v / a)));
    if (std::abs(v_new - v) < 1e-10 * v) return v_new;
    v = v_new;
  }
  return v;
}

namespace {

// Largest level-flight speed at altitude h (T = D root with T - D < 0 above),
// or a negative value if no positive excess thrust above stall.
double MaxLevelSpeed(const Aircraft& ac, double h, double v_top) {
  const double v_stall = StallSpeedFtS(ac, h);
  double v_hi = v_top;
  if (ExcessThrust<double>(ac, v_hi, h) > 0.0) return -1.0;  // beyond the scan
  const double dv = 10.0;
  double v = v_hi;
  while (v - dv > v_stall) {
    if (ExcessThrust<double>(ac, v - dv, h) > 0.0) {
      double lo = v - dv, hi = v;
      for (int i = 0; i < 100 && hi - lo > 1e-11 * hi; ++i) {
        const double mid = 0.5 * (lo + hi);
        (ExcessThrust<double>(ac, mid, h) > 0.0 ? lo : hi) = mid;
      }
      return 0.5 * (lo + hi);
    }
    v -= dv;
  }
  return -1.0;
}

double MaxMachInData(const Aircraft& ac) {
  // The Mach limit when there is one (beyond it the fairing removes the
  // thrust and the extrapolated data mean nothing), else the data's top.
  const double data_top = ac.thrust_lattice().x().back();
  return ac.limits().mach_max > 0.0 ? std::min(ac.limits().mach_max, data_top) : data_top;
}

}  // namespace

double LevelExcessThrustLbf(const Aircraft& aircraft, double speed_ft_s, double altitude_ft) {
  return ExcessThrust<double>(aircraft, speed_ft_s, altitude_ft);
}

double SpecificExcessPowerFtS(const Aircraft& aircraft, double speed_ft_s, double altitude_ft) {
  return speed_ft_s * ExcessThrust<double>(aircraft, speed_ft_s, altitude_ft) /
         aircraft.weight_lbf();
}

absl::StatusOr<DashPoint> FindDashPoint(const Aircraft& aircraft) {
  const Atmosphere& atm = Atmosphere::Standard1976();
  const double h_lo = aircraft.limits().terrain_altitude_ft;
  const double h_hi = aircraft.thrust_lattice().y().back();
  const double v_top = 1.25 * MaxMachInData(aircraft) * 1120.0;  // a <= 1120 ft/s
  // Scan the envelope for the fastest altitude.
  double best_v = -1.0, best_h = 0.0;
  for (double h = h_lo; h <= h_hi; h += 250.0) {
    const double v = MaxLevelSpeed(aircraft, h, v_top);
    if (v > best_v) {
      best_v = v;
      best_h = h;
    }
  }
  if (best_v <= 0.0) {
    return absl::FailedPreconditionError(
        absl::StrFormat("aircraft %s: no level flight with positive excess thrust between %.0f "
                        "and %.0f ft",
                        aircraft.name(), h_lo, h_hi));
  }
  // Golden-section refinement of max_h V_max(h) (robust near sharp fairings),
  // then Newton on g = (T - D, d(T - D)/dh|_V) = 0 in (V, h).
  {
    double a = std::max(h_lo, best_h - 250.0), b = std::min(h_hi, best_h + 250.0);
    const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
    for (int k = 0; k < 80 && b - a > 1e-6; ++k) {
      const double c1 = b - gr * (b - a), c2 = a + gr * (b - a);
      if (MaxLevelSpeed(aircraft, c1, v_top) > MaxLevelSpeed(aircraft, c2, v_top)) {
        b = c2;
      } else {
        a = c1;
      }
    }
    best_h = 0.5 * (a + b);
    best_v = MaxLevelSpeed(aircraft, best_h, v_top);
  }
  Eigen::Vector2d z(best_v, best_h);
  int it = 0;
  double res = 0.0;
  for (; it < 50; ++it) {
    A2 v, h;
    v.value() = A1(z[0], Grad2::Unit(0));
    v.derivatives() = Eigen::Matrix<A1, 2, 1>(A1(1.0, Grad2::Zero()), A1(0.0, Grad2::Zero()));
    h.value() = A1(z[1], Grad2::Unit(1));
    h.derivatives() = Eigen::Matrix<A1, 2, 1>(A1(0.0, Grad2::Zero()), A1(1.0, Grad2::Zero()));
    const A2 g = ExcessThrust<A2>(aircraft, v, h);
    const Eigen::Vector2d r(g.value().value(), g.derivatives()(1).value());
    Eigen::Matrix2d j;
    j.row(0) = g.value().derivatives().transpose();
    j.row(1) = g.derivatives()(1).derivatives().transpose();
    const Eigen::Vector2d dz = j.fullPivLu().solve(-r);
    double step = 1.0;
    if (std::abs(dz[1]) > 500.0) step = 500.0 / std::abs(dz[1]);
    if (std::abs(dz[0]) * step > 50.0) step = 50.0 / std::abs(dz[0]);
    z += step * dz;
    res = std::abs(r[0]) / aircraft.weight_lbf();
    if (std::abs(dz[0]) < 1e-10 * z[0] && std::abs(dz[1]) < 1e-7) {
      ++it;
      break;
    }
  }
  const double r0 = ExcessThrust<double>(aircraft, z[0], z[1]);
  if (!(std::abs(r0) < 1e-8 * aircraft.weight_lbf()) || it >= 50) {
    return absl::InternalError(absl::StrFormat(
        "aircraft %s: dash-point Newton did not converge (V = %.6f ft/s, h = %.3f ft, "
        "T - D = %.3e lbf, residual %.3e)",
        aircraft.name(), z[0], z[1], r0, res));
  }
  DashPoint d;
  d.speed_ft_s = z[0];
  d.altitude_ft = z[1];
  d.energy_ft = z[1] + z[0] * z[0] / (2.0 * kGravityFtPerS2);
  d.mach = z[0] / atm.SpeedOfSound(z[1]);
  const double rho = std::exp(atm.LnDensity(z[1]));
  d.cl = aircraft.weight_lbf() / (0.5 * rho * z[0] * z[0] * aircraft.wing_area_ft2());
  d.newton_iterations = it;
  // Equilibrium costates: lambda_h = 0, lambda_gamma = 2 K lambda_E V^2 C_L / g
  // (so that the optimal C_L is the level-flight one), and lambda_E from
  // dlambda_E/dt = 0, which is affine in lambda_E.
  StateEulerSystem sys(aircraft);
  const double k = aircraft.InducedDragFactor(d.mach);
  auto y_of = [&](double lambda_e) {
    Vec6 y;
    y << d.energy_ft, d.altitude_ft, 0.0, lambda_e, 0.0,
        2.0 * k * lambda_e * z[0] * z[0] * d.cl / kGravityFtPerS2;
    return y;
  };
  const double f1 = sys.Rhs(y_of(-1.0))[kLambdaE];
  const double f2 = sys.Rhs(y_of(-2.0))[kLambdaE];
  // f(lambda) = f1 - (lambda + 1) (f2 - f1) = 0.
  d.lambda_e = -1.0 + f1 / (f2 - f1);
  d.lambda_h = 0.0;
  d.lambda_gamma = y_of(d.lambda_e)[kLambdaGamma];
  if (!(d.lambda_e < 0.0)) {
    return absl::InternalError(absl::StrFormat(
        "aircraft %s: equilibrium lambda_E = %.6g is not negative at the dash point",
        aircraft.name(), d.lambda_e));
  }
  return d;
}

std::vector<EnvelopeSample> LevelFlightEnvelope(const Aircraft& aircraft, int count) {
  std::vector<EnvelopeSample> out;
  const double h_lo = aircraft.limits().terrain_altitude_ft;
  const double h_hi = aircraft.thrust_lattice().y().back();
  const double v_top = 1.25 * MaxMachInData(aircraft) * 1120.0;  // a <= 1120 ft/s
  count = std::max(count, 2);
  for (int i = 0; i < count; ++i) {
    const double h = h_lo + (h_hi - h_lo) * i / (count - 1);
    const double v_max = MaxLevelSpeed(aircraft, h, v_top);
    if (v_max <= 0.0) continue;
    const double v_stall = StallSpeedFtS(aircraft, h);
    double v_min = v_stall;
    if (ExcessThrust<double>(aircraft, v_stall, h) < 0.0) {
      double lo = v_stall, hi = v_max;  // thrust-limited low-speed boundary
      for (int k = 0; k < 200 && hi - lo > 1e-9 * hi; ++k) {
        const double mid = 0.5 * (lo + hi);
        (ExcessThrust<double>(aircraft, mid, h) > 0.0 ? hi : lo) = mid;
      }
      v_min = 0.5 * (lo + hi);
    }
    out.push_back({h, v_min, v_max});
  }
  return out;
}

std::vector<EnergyClimbPoint> EnergyClimbSchedule(const Aircraft& aircraft, double min_energy_ft,
                                                  double max_energy_ft, int count) {
  std::vector<EnergyClimbPoint> out;
  const double h_lo = aircraft.limits().terrain_altitude_ft;
  const Atmosphere& atm = Atmosphere::Standard1976();
  count = std::max(count, 2);
  for (int i = 0; i < count; ++i) {
    const double e = min_energy_ft + (max_energy_ft - min_energy_ft) * i / (count - 1);
    auto ps = [&](double h) {
      const double v = std::sqrt(2.0 * kGravityFtPerS2 * std::max(e - h, 0.0));
      if (v < 1.05 * StallSpeedFtS(aircraft, h)) return -1e300;
      return SpecificExcessPowerFtS(aircraft, v, h);
    };
    const int scan = 400;
    const double h_top = std::min(e, aircraft.thrust_lattice().y().back());
    double best = -1e300, best_h = h_lo;
    for (int k = 0; k <= scan; ++k) {
      const double h = h_lo + (h_top - h_lo) * k / scan;
      const double p = ps(h);
      if (p > best) {
        best = p;
        best_h = h;
      }
    }
    if (best <= -1e299) continue;
    const double dh = (h_top - h_lo) / scan;
    double a = std::max(h_lo, best_h - dh), b = std::min(h_top, best_h + dh);
    const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
    for (int k = 0; k < 60 && b - a > 1e-3; ++k) {
      const double c = b - gr * (b - a), d = a + gr * (b - a);
      if (ps(c) > ps(d)) {
        b = d;
      } else {
        a = c;
      }
    }
    const double h = 0.5 * (a + b);
    const double v = std::sqrt(2.0 * kGravityFtPerS2 * (e - h));
    out.push_back({e, h, v, v / atm.SpeedOfSound(h), ps(h)});
  }
  return out;
}

}  // namespace gtgen::core
