#include "core/climb.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/atmosphere.h"
#include "core/autodiff.h"
#include "core/envelope.h"
#include "core/integrator.h"
#include "core/units.h"

namespace gtgen::core {

namespace {

using C1 = Eigen::AutoDiffScalar<ClimbVec>;
using C1Vec = Eigen::Matrix<C1, kClimbStates, 1>;
using C2 = Eigen::AutoDiffScalar<C1Vec>;
constexpr int kN = kClimbStates;
constexpr int kAug = kClimbStates + 1;  // y and the free-arc duration
using AugVec = Eigen::Matrix<double, kAug, 1>;
using AugMat = Eigen::Matrix<double, kAug, kAug>;

AircraftLimits NoFairings(const AircraftLimits& limits) {
  AircraftLimits l = limits;
  l.mach_max = 0.0;
  l.dynamic_pressure_max_psf = 0.0;
  return l;
}

ClimbVec SymplecticGradient(const ClimbVec& grad) {
  ClimbVec r;
  r.head<4>() = grad.tail<4>();
  r.tail<4>() = -grad.head<4>();
  return r;
}

}  // namespace

ClimbSystem::ClimbSystem(const Aircraft& aircraft, bool variable_mass)
    : aircraft_(aircraft.WithLimits(NoFairings(aircraft.limits()))),
      fuel_flow_factor_(variable_mass ? 1.0 : 0.0) {}

template <typename T>
T ClimbSystem::ClampCl(const T& cl, const T& cl_max) {
  if (Value(cl) > Value(cl_max)) return cl_max;
  if (Value(cl) < -Value(cl_max)) return -cl_max;
  return cl;
}

template <typename T>
ClimbSystem::Flight<T> ClimbSystem::FlightAt(const T& altitude_ft, const T& speed_ft_s) const {
  using std::exp;
  const Atmosphere& atm = Atmosphere::Standard1976();
  Flight<T> p;
  p.rho = exp(atm.LnDensity(altitude_ft));
  p.a = atm.SpeedOfSound(altitude_ft);
  p.mach = speed_ft_s / p.a;
  p.q = 0.5 * p.rho * speed_ft_s * speed_ft_s;
  p.cd0 = aircraft_.Cd0(p.mach);
  p.k = aircraft_.InducedDragFactor(p.mach);
  p.cl_max = aircraft_.ClMax(p.mach);
  p.thrust = aircraft_.Thrust(p.mach, altitude_ft, p.rho, p.a);
  return p;
}

template <typename T>
void ClimbSystem::RatesT(const T* y, const Flight<T>& p, const T& cl,
                         const ClimbModelVariant& variant, T* f) const {
  using std::cos;
  using std::sin;
  const T& h = y[kClimbAltitude];
  const T& v = y[kClimbSpeed];
  const T& gam = y[kClimbPathAngle];
  const T& w = y[kClimbWeight];
  const double s = aircraft_.wing_area_ft2();
  const double g = kGravityFtPerS2;
  const T drag = p.q * s * (p.cd0 + p.k * cl * cl);
  T lift = p.q * s * cl;
  T thrust_axial = p.thrust;
  if (variant.body_axis_thrust) {
    const T alpha = cl / (p.cl_max / (variant.alpha_max_deg * kRadPerDeg));
    thrust_axial = p.thrust * cos(alpha);
    lift = lift + p.thrust * sin(alpha);
  }
  f[0] = v * sin(gam);
  if (variant.spherical_earth) {
    const T r = variant.earth_radius_ft + h;
    const T g_r = variant.mu_ft3_s2 / (r * r);
    f[1] = g * (thrust_axial - drag) / w - g_r * sin(gam);
    f[2] = (g / v) * (lift / w - (g_r / g) * cos(gam)) + v * cos(gam) / r;
  } else {
    f[1] = g * (thrust_axial - drag) / w - g * sin(gam);
    f[2] = (g / v) * (lift / w - cos(gam));
  }
  f[3] = -fuel_flow_factor_ * p.thrust / aircraft_.specific_impulse_s();
}

template <typename T>
T ClimbSystem::ClT(const T* y, const Flight<T>& p) const {
  return ClampCl<T>(y[kClimbLambdaGamma] / (2.0 * p.k * y[kClimbSpeed] * y[kClimbLambdaV]),
                    p.cl_max);
}

template <typename T>
T ClimbSystem::HamiltonianT(const T* y) const {
  const Flight<T> p = FlightAt(y[kClimbAltitude], y[kClimbSpeed]);
  T f[4];
  RatesT(y, p, ClT(y, p), ClimbModelVariant{}, f);
  T hamiltonian = y[kClimbLambdaH] * f[0] + y[kClimbLambdaV] * f[1] + y[kClimbLambdaGamma] * f[2];
  if (fuel_flow_factor_ != 0.0) hamiltonian += y[kClimbLambdaW] * f[3];
  return hamiltonian;
}

double ClimbSystem::Hamiltonian(const ClimbVec& y) const { return HamiltonianT<double>(y.data()); }

ClimbVec ClimbSystem::Rhs(const ClimbVec& y) const {
  return SymplecticGradient(HamiltonianGradient(y));
}

void ClimbSystem::RhsAndJacobian(const ClimbVec& y, ClimbVec* rhs, ClimbMat* jacobian) const {
  C2 ya[kN];
  for (int i = 0; i < kN; ++i) {
    ya[i].value() = C1(y[i], ClimbVec::Unit(i));
    ya[i].derivatives() = C1Vec::Constant(C1(0.0, ClimbVec::Zero()));
    ya[i].derivatives()(i) = C1(1.0, ClimbVec::Zero());
  }
  const C2 hd = HamiltonianT(ya);
  ClimbVec grad;
  ClimbMat hess;
  for (int i = 0; i < kN; ++i) {
    grad[i] = hd.derivatives()(i).value();
    hess.row(i) = hd.derivatives()(i).derivatives().transpose();
  }
  *rhs = SymplecticGradient(grad);
  jacobian->topRows<4>() = hess.bottomRows<4>();
  jacobian->bottomRows<4>() = -hess.topRows<4>();
}

double ClimbSystem::Mach(const ClimbVec& y) const {
  return y[kClimbSpeed] / Atmosphere::Standard1976().SpeedOfSound(y[kClimbAltitude]);
}

double ClimbSystem::Cl(const ClimbVec& y) const {
  return ClT(y.data(), FlightAt(y[kClimbAltitude], y[kClimbSpeed]));
}

ClimbVec ClimbSystem::ClGradient(const ClimbVec& y) const {
  C1 ya[kN];
  for (int i = 0; i < kN; ++i) ya[i] = C1(y[i], ClimbVec::Unit(i));
  return ClT(ya, FlightAt(ya[kClimbAltitude], ya[kClimbSpeed])).derivatives();
}

ClimbVec ClimbSystem::HamiltonianGradient(const ClimbVec& y) const {
  C1 ya[kN];
  for (int i = 0; i < kN; ++i) ya[i] = C1(y[i], ClimbVec::Unit(i));
  return HamiltonianT(ya).derivatives();
}

double ClimbSystem::LevelCl(double altitude_ft, double speed_ft_s, double weight_lbf) const {
  const double rho = std::exp(Atmosphere::Standard1976().LnDensity(altitude_ft));
  return 2.0 * weight_lbf / (rho * speed_ft_s * speed_ft_s * aircraft_.wing_area_ft2());
}

double ClimbSystem::LoadFactor(const ClimbVec& y) const {
  return Cl(y) / LevelCl(y[kClimbAltitude], y[kClimbSpeed], y[kClimbWeight]);
}

double ClimbSystem::Thrust(double altitude_ft, double speed_ft_s) const {
  const Atmosphere& atm = Atmosphere::Standard1976();
  const double rho = std::exp(atm.LnDensity(altitude_ft));
  const double a = atm.SpeedOfSound(altitude_ft);
  return aircraft_.Thrust(speed_ft_s / a, altitude_ft, rho, a);
}

Eigen::Vector2d ClimbSystem::LevelRunRhs(double altitude_ft, double speed_ft_s,
                                         double weight_lbf) const {
  ClimbVec y = ClimbVec::Zero();
  y[kClimbAltitude] = altitude_ft;
  y[kClimbSpeed] = speed_ft_s;
  y[kClimbWeight] = weight_lbf;
  const Eigen::Vector4d f = Rates(y, LevelCl(altitude_ft, speed_ft_s, weight_lbf), {});
  return {f[1], f[3]};
}

ClimbProblem BrysonMinTimeClimb() { return ClimbProblem{}; }

namespace {

double Smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

// The guess: a time table of y along a smoothed energy-state path from `y0`
// (state part) to the final state, with the energy-state costates
// (lambda_h = lambda_E = -1/P_s, lambda_V = lambda_E V/g, lambda_gamma from
// C_L = level C_L, lambda_W = time-to-go / W).
struct GuessTable {
  std::vector<double> t;
  std::vector<ClimbVec> y;
  // The energy-state minimum time to the final energy: integral of dE / P_s
  // along the unsmoothed P_s-maximizing schedule (weight W0, the zoom
  // instantaneous).
  double energy_state_s = 0.0;
  ClimbVec At(double time) const {
    if (time <= t.front()) return y.front();
    if (time >= t.back()) return y.back();
    const size_t i = std::upper_bound(t.begin(), t.end(), time) - t.begin();
    const double f = (time - t[i - 1]) / (t[i] - t[i - 1]);
    return (1.0 - f) * y[i - 1] + f * y[i];
  }
};

GuessTable EnergyStateGuess(const ClimbSystem& sys, const Aircraft& free_aircraft,
                            const Eigen::Vector4d& x0, const ClimbProblem& p) {
  const double g = kGravityFtPerS2;
  const Atmosphere& atm = Atmosphere::Standard1976();
  const double e0 = x0[0] + x0[1] * x0[1] / (2.0 * g);
  const double ef = p.final_altitude_ft + p.final_speed_ft_s * p.final_speed_ft_s / (2.0 * g);
  const int count = 300;
  const std::vector<EnergyClimbPoint> sched = EnergyClimbSchedule(free_aircraft, e0, ef, count);
  const int m = static_cast<int>(sched.size());
  double energy_state_s = 0.0;
  for (int i = 1; i < m; ++i) {
    const double pa = std::max(sched[i - 1].specific_excess_power_ft_s, 1e-6);
    const double pb = std::max(sched[i].specific_excess_power_ft_s, 1e-6);
    energy_state_s += 0.5 * (sched[i].energy_ft - sched[i - 1].energy_ft) * (1.0 / pa + 1.0 / pb);
  }
  // Smooth the schedule (its transonic jump) by a moving average over +-3000
  // ft of energy, and blend it out of the initial altitude.
  std::vector<double> es(m), h(m), v(m), ps(m);
  const double window = 3000.0;
  for (int i = 0; i < m; ++i) {
    es[i] = sched[i].energy_ft;
    double sum = 0.0;
    int n = 0;
    for (int j = 0; j < m; ++j) {
      if (std::abs(sched[j].energy_ft - es[i]) <= window) {
        sum += sched[j].altitude_ft;
        ++n;
      }
    }
    const double start = Smoothstep((es[i] - e0) / (0.05 * (ef - e0)));
    h[i] = x0[0] + start * (sum / n - x0[0]);
    v[i] = std::sqrt(2.0 * g * (es[i] - h[i]));
  }
  // P_s = V (T - D) / W in level flight = V dV/dt / g.
  auto excess_power = [&](double hi, double vi, double w) {
    return vi * sys.LevelRunRhs(hi, vi, w)[0] / g;
  };
  // Phase A: along the smoothed schedule, dt = dE / P_s.
  struct Row {
    double t, h, v, lambda_e;
  };
  std::vector<Row> rows;
  double t = 0.0;
  for (int i = 0; i < m; ++i) {
    ps[i] = std::max(excess_power(h[i], v[i], x0[3]), 20.0);
    if (i > 0) t += 0.5 * (es[i] - es[i - 1]) * (1.0 / ps[i] + 1.0 / ps[i - 1]);
    rows.push_back({t, h[i], v[i], -1.0 / ps[i]});
  }
  // Phase B: the zoom at constant energy from the schedule's last point to
  // the final state, h following a smoothstep in time whose steepest path
  // angle is about 30 deg.
  const double ha = h[m - 1], va = v[m - 1];
  const double dh = p.final_altitude_ft - ha;
  const double vmid = 0.5 * (va + p.final_speed_ft_s);
  const double zoom_s = std::max(10.0, 1.5 * std::abs(dh) / (0.5 * vmid));
  const double lambda_e_end = rows.back().lambda_e;
  for (int k = 1; k <= 60; ++k) {
    const double s = k / 60.0;
    const double hk = ha + dh * Smoothstep(s);
    const double ek = es[m - 1] + (ef - es[m - 1]) * s;
    rows.push_back({t + zoom_s * s, hk, std::sqrt(std::max(2.0 * g * (ek - hk), 1.0)), lambda_e_end});
  }
  const double tf = rows.back().t;
  GuessTable out;
  out.energy_state_s = energy_state_s;
  double w = x0[3];
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    if (i > 0 && sys.variable_mass()) {
      w -= 0.5 * (sys.Thrust(r.h, r.v) + sys.Thrust(rows[i - 1].h, rows[i - 1].v)) /
           free_aircraft.specific_impulse_s() * (r.t - rows[i - 1].t);
    }
    const size_t a = i > 0 ? i - 1 : 0, b = std::min(i + 1, rows.size() - 1);
    const double hdot = (rows[b].h - rows[a].h) / (rows[b].t - rows[a].t);
    const double gam = std::asin(std::clamp(hdot / r.v, -0.9, 0.9));
    const double mach = r.v / atm.SpeedOfSound(r.h);
    const double k = free_aircraft.InducedDragFactor(mach);
    ClimbVec y;
    y << r.h, r.v, gam, w, r.lambda_e, r.lambda_e * r.v / g, 0.0, (tf - r.t) / w;
    y[kClimbLambdaGamma] = 2.0 * k * r.v * y[kClimbLambdaV] * sys.LevelCl(r.h, r.v, w) * std::cos(gam);
    out.t.push_back(r.t);
    out.y.push_back(y);
  }
  out.y.front()[kClimbAltitude] = x0[0];
  out.y.front()[kClimbSpeed] = x0[1];
  out.y.front()[kClimbPathAngle] = x0[2];
  out.y.back()[kClimbPathAngle] = p.final_path_angle_rad;
  return out;
}


}  // namespace

template <typename T>
T ClimbSystem::LevelClGapT(const T* y) const {
  const Flight<T> p = FlightAt(y[kClimbAltitude], y[kClimbSpeed]);
  const T level = 2.0 * y[kClimbWeight] /
                  (p.rho * y[kClimbSpeed] * y[kClimbSpeed] * aircraft_.wing_area_ft2());
  return ClT(y, p) - level;
}

double ClimbSystem::LevelClGap(const ClimbVec& y, ClimbVec* gradient) const {
  if (gradient == nullptr) return LevelClGapT<double>(y.data());
  C1 ya[kN];
  for (int i = 0; i < kN; ++i) ya[i] = C1(y[i], ClimbVec::Unit(i));
  const C1 gap = LevelClGapT(ya);
  *gradient = gap.derivatives();
  return gap.value();
}

// --- ClimbShootingSystem -----------------------------------------------------

absl::StatusOr<std::unique_ptr<ClimbShootingSystem>> ClimbShootingSystem::Create(
    const ClimbSystem& system, bool terrain_arc, double rtol, const ClimbVec& scale) {
  std::unique_ptr<ClimbShootingSystem> self(new ClimbShootingSystem(system, terrain_arc));
  // The level run: (V, W) at the altitude of the first LevelRun argument; its
  // Jacobian by central differences (it only drives the corrector, not the
  // accuracy).
  IntegratorOptions lo;
  lo.rtol = rtol;
  lo.atol = {rtol * scale[kClimbSpeed], rtol * scale[kClimbWeight]};
  const ClimbShootingSystem* me = self.get();
  auto rhs = [me](double, const double* u, double* du) {
    if (!(u[0] > 1.0)) return -1;
    const Eigen::Vector2d f = me->system_.LevelRunRhs(me->level_altitude_ft_, u[0], u[1]);
    du[0] = f[0];
    du[1] = f[1];
    return 0;
  };
  auto jac = [me](double, const double* u, double* j) {
    for (int c = 0; c < 2; ++c) {
      double up[2] = {u[0], u[1]}, um[2] = {u[0], u[1]};
      const double d = 1e-6 * std::max(1.0, std::abs(u[c]));
      up[c] += d;
      um[c] -= d;
      const Eigen::Vector2d fp = me->system_.LevelRunRhs(me->level_altitude_ft_, up[0], up[1]);
      const Eigen::Vector2d fm = me->system_.LevelRunRhs(me->level_altitude_ft_, um[0], um[1]);
      j[2 * c] = (fp[0] - fm[0]) / (2 * d);
      j[2 * c + 1] = (fp[1] - fm[1]) / (2 * d);
    }
    return 0;
  };
  auto level = OdeIntegrator::Create(2, rhs, jac, lo);
  if (!level.ok()) return level.status();
  self->level_ = std::move(*level);
  return self;
}

bool ClimbShootingSystem::Valid(const ClimbVec& y) {
  return y[kClimbSpeed] > 1.0 && y[kClimbWeight] > 0.0 && y.allFinite();
}

ClimbVec ClimbShootingSystem::Rhs(const ClimbVec& y, const ArcParams& p) const {
  return p[0] * system_.Rhs(y);
}

void ClimbShootingSystem::RhsAndJacobian(const ClimbVec& y, const ArcParams& p, ClimbVec* rhs,
                                         ClimbMat* f_y, ClimbVec* f_p) const {
  system_.RhsAndJacobian(y, f_p, f_y);  // f and df/dy in physical time
  *rhs = p[0] * *f_p;
  *f_y *= p[0];
}

absl::Status ClimbShootingSystem::LevelRun(
    const State& x0, double t1_s, Eigen::Vector2d* vw,
    std::vector<std::pair<double, Eigen::VectorXd>>* samples) const {
  Eigen::VectorXd u0(2), u1(2);
  u0 << x0[kClimbSpeed], x0[kClimbWeight];
  if (t1_s <= 0.0) {
    *vw = u0;
    return absl::OkStatus();
  }
  level_altitude_ft_ = x0[kClimbAltitude];
  absl::Status st = level_->Integrate(0.0, u0, t1_s, &u1, nullptr, nullptr, samples);
  if (!st.ok()) return st;
  *vw = u1;
  return absl::OkStatus();
}

absl::Status ClimbShootingSystem::InitialState(const State& x0, const Params& p, State* x,
                                               Eigen::Matrix<double, 4, 2>* dx_dp) const {
  if (!(p[kFreeArcDuration] > 0.0)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "free-arc duration t_f - t_1 = %.6g s: must be > 0", p[kFreeArcDuration]));
  }
  const double t1 = terrain_arc_ ? std::max(p[kLevelRunDuration], 0.0) : 0.0;
  Eigen::Vector2d vw;
  if (absl::Status st = LevelRun(x0, t1, &vw); !st.ok()) return st;
  *x = x0;
  (*x)[kClimbSpeed] = vw[0];
  (*x)[kClimbWeight] = vw[1];
  dx_dp->setZero();
  if (terrain_arc_) {  // d x(t_1) / d t_1: the level run's rates at t_1
    const Eigen::Vector2d f = system_.LevelRunRhs(x0[kClimbAltitude], vw[0], vw[1]);
    (*dx_dp)(kClimbSpeed, kLevelRunDuration) = f[0];
    (*dx_dp)(kClimbWeight, kLevelRunDuration) = f[1];
  }
  return absl::OkStatus();
}

void ClimbShootingSystem::BoundaryResidual(const ClimbVec& y0, const ClimbVec& yf,
                                           const Params& p, Params* g,
                                           Eigen::Matrix<double, 2, kDim>* g_y0,
                                           Eigen::Matrix<double, 2, kDim>* g_yf,
                                           Eigen::Matrix2d* g_p) const {
  if (g_y0) g_y0->setZero();
  if (g_yf) g_yf->setZero();
  if (g_p) g_p->setZero();
  (*g)[0] = system_.Hamiltonian(yf) + 1.0;
  if (g_yf) g_yf->row(0) = system_.HamiltonianGradient(yf).transpose();
  if (terrain_arc_) {
    ClimbVec gradient;
    (*g)[1] = system_.LevelClGap(y0, g_y0 ? &gradient : nullptr);
    if (g_y0) g_y0->row(1) = gradient.transpose();
  } else {
    (*g)[1] = p[kLevelRunDuration];
    if (g_p) (*g_p)(1, kLevelRunDuration) = 1.0;
  }
}

ClimbShootingSystem::Params ClimbShootingSystem::BoundaryScale() const {
  return {1.0, terrain_arc_ ? kSwitchScale : kLevelRunScale_s};
}

ClimbShootingSystem::Params ClimbShootingSystem::ParamLowerBound() const {
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  return {kNone, terrain_arc_ ? 0.0 : kNone};
}

namespace {

absl::Status ValidateClimbProblem(const Aircraft& aircraft, const ClimbProblem& p) {
  auto finite = [](const char* field, double v) -> absl::Status {
    if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat(field, ": not finite"));
    return absl::OkStatus();
  };
  const std::pair<const char*, double> fields[] = {
      {"initial_altitude_ft", p.initial_altitude_ft}, {"initial_speed_ft_s", p.initial_speed_ft_s},
      {"initial_path_angle_rad", p.initial_path_angle_rad},
      {"initial_weight_lbf", p.initial_weight_lbf}, {"final_altitude_ft", p.final_altitude_ft},
      {"final_speed_ft_s", p.final_speed_ft_s}, {"final_path_angle_rad", p.final_path_angle_rad}};
  for (const auto& [f, v] : fields) {
    if (absl::Status st = finite(f, v); !st.ok()) return st;
  }
  if (!(p.initial_speed_ft_s > 0.0)) return absl::InvalidArgumentError("initial_speed_ft_s: must be > 0");
  if (!(p.final_speed_ft_s > 0.0)) return absl::InvalidArgumentError("final_speed_ft_s: must be > 0");
  if (!(p.initial_weight_lbf > 0.0)) return absl::InvalidArgumentError("initial_weight_lbf: must be > 0");
  if (std::abs(p.initial_path_angle_rad) >= 0.5 * kPi || std::abs(p.final_path_angle_rad) >= 0.5 * kPi) {
    return absl::InvalidArgumentError("path angle: |gamma| must be < pi/2");
  }
  if (p.variable_mass && !(aircraft.specific_impulse_s() > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("specific_impulse_s: aircraft ", aircraft.name(),
                     " gives none; needed for the variable-mass option"));
  }
  const double g = kGravityFtPerS2;
  const double e0 = p.initial_altitude_ft + p.initial_speed_ft_s * p.initial_speed_ft_s / (2 * g);
  const double ef = p.final_altitude_ft + p.final_speed_ft_s * p.final_speed_ft_s / (2 * g);
  if (!(ef > e0)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "final state: energy %.1f ft must exceed the initial %.1f ft (a climb)", ef, e0));
  }
  return absl::OkStatus();
}

}  // namespace

Eigen::Vector4d ClimbSystem::Rates(const ClimbVec& y, double cl,
                                   const ClimbModelVariant& variant) const {
  const double h = y[kClimbAltitude];
  // The atmosphere's argument: geopotential altitude if h is geometric.
  const double h_atm = variant.geometric_altitude
                           ? h * variant.atmosphere_radius_ft / (variant.atmosphere_radius_ft + h)
                           : h;
  Eigen::Vector4d f;
  RatesT(y.data(), FlightAt(h_atm, y[kClimbSpeed]), cl, variant, f.data());
  return f;
}


namespace {

constexpr int kBaseArcs = 48;  // the mesh of the first solve from the guess
// Central-difference step of the Jacobian check in the scaled unknowns: at
// rtol 1e-12 the quotient's noise is ~1e-12 / 1e-4 and its truncation ~1e-8.
constexpr double kJacobianCheckStep = 1e-4;

using ClimbSolver = ShootingSolverT<ClimbShootingSystem>;
using ClimbSolution = ClimbSolver::Solution;

struct Prepared {
  std::unique_ptr<ClimbSystem> sys;
  GuessTable guess;
  ClimbVec scale;
  bool terrain = false;
  double t1_guess = 0.0;
  ShootingProblemT<4> problem;  // x0 = (h, V, gamma, W)(0); xf = (h, V, gamma)(t_f), lambda_W = 0
};

absl::StatusOr<Prepared> Prepare(const Aircraft& aircraft, const ClimbProblem& problem,
                                 const ClimbOptions& options) {
  if (absl::Status st = ValidateClimbProblem(aircraft, problem); !st.ok()) return st;
  if (options.nodes < 2 || options.nodes > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("nodes = ", options.nodes, ": must be between 2 and 1000"));
  }
  if (!(options.rtol >= 1e-14 && options.rtol <= 1e-6)) {
    return absl::InvalidArgumentError("rtol: must be in [1e-14, 1e-6]");
  }
  Prepared c;
  // Start from the variable-mass model when the aircraft has an Isp (the
  // constant-weight solution is reached from it by continuation).
  c.sys = std::make_unique<ClimbSystem>(aircraft, aircraft.specific_impulse_s() > 0.0);
  AircraftLimits free_limits = NoFairings(aircraft.limits());
  free_limits.terrain_altitude_ft = problem.initial_altitude_ft;
  const Aircraft free_aircraft = aircraft.WithLimits(free_limits);
  c.terrain = problem.terrain_arc && problem.initial_path_angle_rad == 0.0;
  c.problem.x0 << problem.initial_altitude_ft, problem.initial_speed_ft_s,
      problem.initial_path_angle_rad, problem.initial_weight_lbf;
  c.problem.xf << problem.final_altitude_ft, problem.final_speed_ft_s,
      problem.final_path_angle_rad, 0.0;
  c.guess = EnergyStateGuess(*c.sys, free_aircraft, c.problem.x0, problem);
  if (c.terrain) {  // level run of the guess: until the path leaves the terrain by 100 ft
    for (size_t i = 0; i < c.guess.t.size(); ++i) {
      if (c.guess.y[i][kClimbAltitude] > problem.initial_altitude_ft + 100.0) break;
      c.t1_guess = c.guess.t[i];
    }
  }
  c.scale << 1e4, 1e3, 0.3, 1e4, 0, 0, 0, 0;
  for (const ClimbVec& y : c.guess.y) {
    for (int i = 4; i < kN; ++i) c.scale[i] = std::max(c.scale[i], std::abs(y[i]));
  }
  return c;
}

// Node times of `arcs` equal arcs of the normalized free arc, tau in [0, 1].
std::vector<double> FreeArcNodeTimes(int arcs) {
  std::vector<double> tau(arcs + 1);
  for (int j = 0; j <= arcs; ++j) tau[j] = static_cast<double>(j) / arcs;
  return tau;
}

// The guess's nodes on `arcs` arcs, its level run and free-arc duration.
ClimbSolution GuessSolution(const Prepared& c, int arcs) {
  ClimbSolution s;
  s.node_times_s = FreeArcNodeTimes(arcs);
  const double t2 = c.guess.t.back() - c.t1_guess;
  for (int j = 0; j < arcs; ++j) s.nodes.push_back(c.guess.At(c.t1_guess + t2 * j / arcs));
  s.params << t2, c.t1_guess;
  return s;
}

// The solve: from the guess on the base mesh; continuation in the fuel flow
// to constant weight if asked; then the requested mesh.
struct Solved {
  Prepared prep;
  std::unique_ptr<ClimbShootingSystem> shooting;
  std::unique_ptr<ClimbSolver> solver;  // of the last stage
  ClimbSolution solution;
  std::vector<ClimbStage> stages;
  bool converged = false;
  std::string why;
  SolveReport last;
  long rhs = 0, jac = 0, steps = 0;
};

absl::StatusOr<Solved> Solve(const Aircraft& aircraft, const ClimbProblem& problem,
                             const ClimbOptions& options) {
  auto prep = Prepare(aircraft, problem, options);
  if (!prep.ok()) return prep.status();
  Solved s;
  s.prep = std::move(*prep);
  ClimbSystem& sys = *s.prep.sys;
  auto shooting = ClimbShootingSystem::Create(sys, s.prep.terrain, options.rtol, s.prep.scale);
  if (!shooting.ok()) return shooting.status();
  s.shooting = std::move(*shooting);
  ShootingOptionsT<kClimbStates> so;
  so.rtol = options.rtol;
  so.scale = s.prep.scale;
  so.max_iterations = options.max_iterations;
  so.tolerance = options.tolerance;
  // From the energy-state guess the first two iterations backtrack to 1/64
  // and 1/4 (8 rejected trials, 4 of them integrated to the end); the 6
  // shorter ones then cost a plain integration each instead of a sensitivity
  // one (the first trial of an iteration stays a full evaluation).
  so.plain_backtracking = options.plain_backtracking;
  // One stage: a fresh solver (its arc cache must not outlive a change of the
  // fuel flow), solving from the current solution.
  auto run = [&](const std::string& name) -> absl::StatusOr<bool> {
    auto solver = ClimbSolver::Create(*s.shooting, so);
    if (!solver.ok()) return solver.status();
    s.solver = std::move(*solver);
    s.last = s.solver->Solve(s.prep.problem, &s.solution);
    const bool plain = s.last.converged() && s.last.message == "converged";
    s.stages.push_back({name, s.last.iterations, s.last.residual_norm, s.last.converged(),
                        plain ? "" : s.last.message, s.last});
    s.rhs += s.last.rhs_evaluations;
    s.jac += s.last.jacobian_evaluations;
    s.steps += s.last.integration_steps;
    s.converged = s.last.converged();
    if (!s.converged) s.why = absl::StrCat(name, ": ", DescribeSolve(s.last));
    return s.converged;
  };
  s.solution = GuessSolution(s.prep, kBaseArcs);
  auto ok = run(absl::StrCat("energy-state guess, ", kBaseArcs, " arcs"));
  if (!ok.ok()) return ok.status();
  if (*ok && !problem.variable_mass && sys.fuel_flow_factor() != 0.0) {
    for (double f : {0.5, 0.25, 0.0}) {
      sys.set_fuel_flow_factor(f);
      ok = run(absl::StrFormat("fuel-flow factor %.2f", f));
      if (!ok.ok()) return ok.status();
      if (!*ok) break;
    }
  }
  if (*ok && options.nodes != kBaseArcs) {
    if (absl::Status st = Remesh(*s.solver, FreeArcNodeTimes(options.nodes), &s.solution);
        !st.ok()) {
      return st;
    }
    ok = run(absl::StrCat("remesh to ", options.nodes, " arcs"));
    if (!ok.ok()) return ok.status();
  }
  return s;
}

}  // namespace

absl::StatusOr<double> ClimbShootingJacobianCheck(const Aircraft& aircraft,
                                                  const ClimbProblem& problem,
                                                  const ClimbOptions& options) {
  auto s = Solve(aircraft, problem, options);
  if (!s.ok()) return s.status();
  if (!s->converged) return absl::InternalError(absl::StrCat("not converged: ", s->why));
  return ShootingJacobianError(*s->solver, s->prep.problem, s->solution, kJacobianCheckStep);
}

absl::StatusOr<ClimbResult> SolveMinTimeClimb(const Aircraft& aircraft, const ClimbProblem& problem,
                                             const ClimbOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  auto solved = Solve(aircraft, problem, options);
  if (!solved.ok()) return solved.status();
  Solved& s = *solved;
  const ClimbSystem& sys = *s.prep.sys;
  const std::vector<ClimbVec>& nodes = s.solution.nodes;
  const int arcs = s.solution.arcs();
  ClimbResult result;
  result.energy_state_time_s = s.prep.guess.energy_state_s;
  result.guess_time_s = s.prep.guess.t.back();
  result.converged = s.converged;
  result.stages = s.stages;
  for (const ClimbStage& st : s.stages) result.iterations += st.iterations;
  result.report = s.last;
  result.residual_norm = s.last.residual_norm;
  result.residual_history = s.last.residual_history;
  result.worst_residual = s.last.worst_residual;
  const double t2 = s.solution.params[ClimbShootingSystem::kFreeArcDuration];
  const double t1 =
      s.prep.terrain ? std::max(s.solution.params[ClimbShootingSystem::kLevelRunDuration], 0.0)
                     : 0.0;
  result.final_time_s = t1 + t2;
  result.terrain_run_s = t1;
  result.initial_y = nodes[0];
  if (s.converged) {
    const std::string& note = s.stages.back().note;
    const int stages = static_cast<int>(s.stages.size());
    result.message = absl::StrFormat("converged in %d Newton iterations (%d stage%s)%s",
                                     result.iterations, stages, stages == 1 ? "" : "s",
                                     note.empty() ? "" : absl::StrCat("; ", note));
  } else {
    const int w = result.worst_residual, base = kN * (arcs - 1);
    const std::string where =
        w < base ? absl::StrFormat("continuity of component %d at node %d", w % kN, w / kN + 1)
                 : absl::StrFormat("terminal condition %d", w - base);
    result.message = absl::StrFormat("not converged (%s): scaled residual %.3g at %s",
                                     s.why, result.residual_norm, where);
  }
  // The path: the level run, then every integration step of every arc.
  std::vector<std::pair<double, Eigen::VectorXd>> level;
  const double h0 = problem.initial_altitude_ft;
  Eigen::Vector2d vw;
  if (absl::Status st = s.shooting->LevelRun(s.prep.problem.x0, t1, &vw, &level); !st.ok()) {
    return st;
  }
  const Atmosphere& atm = Atmosphere::Standard1976();
  for (const auto& [t, u] : level) {
    result.path.push_back({t, h0, u[0], 0.0, u[1], u[0] / atm.SpeedOfSound(h0),
                           sys.LevelCl(h0, u[0], u[1]), 1.0, std::nan("")});
  }
  std::vector<std::pair<double, ClimbVec>> free_arc;
  if (absl::Status st = s.solver->Trajectory(s.solution, &free_arc); !st.ok()) return st;
  for (auto& [t, y] : free_arc) t = t1 + t * t2;  // tau -> t [s]
  result.final_weight_lbf = free_arc.back().second[kClimbWeight];
  if (!level.empty()) result.path.pop_back();  // t_1 again as the free arc's first sample
  for (const auto& [t, y] : free_arc) {
    result.path.push_back({t, y[kClimbAltitude], y[kClimbSpeed], y[kClimbPathAngle],
                           y[kClimbWeight], sys.Mach(y), sys.Cl(y), sys.LoadFactor(y),
                           sys.Hamiltonian(y)});
  }
  result.min_altitude_ft = result.max_altitude_ft = h0;
  result.min_cl = 1e300;
  result.max_cl = -1e300;
  for (const ClimbSample& p : result.path) {
    result.min_altitude_ft = std::min(result.min_altitude_ft, p.altitude_ft);
    result.max_altitude_ft = std::max(result.max_altitude_ft, p.altitude_ft);
    result.max_speed_ft_s = std::max(result.max_speed_ft_s, p.speed_ft_s);
    result.max_mach = std::max(result.max_mach, p.mach);
    result.min_cl = std::min(result.min_cl, p.cl);
    result.max_cl = std::max(result.max_cl, p.cl);
    if (std::isfinite(p.hamiltonian)) {
      result.hamiltonian_max_deviation =
          std::max(result.hamiltonian_max_deviation, std::abs(p.hamiltonian + 1.0));
    }
  }
  // Costates on the level run (h, gamma held by the constraint): the reduced
  // Hamiltonian lambda_V dV/dt + lambda_W dW/dt = -1 gives lambda_V; lambda_W
  // follows lambda_W' = -lambda_V d(dV/dt)/dW backward from t_1.
  std::vector<Eigen::Vector2d> level_lambda(level.size());
  {
    double lw = nodes[0][kClimbLambdaW];
    for (size_t k = level.size(); k-- > 0;) {
      const double v = level[k].second[0], w = level[k].second[1];
      const Eigen::Vector2d f = sys.LevelRunRhs(h0, v, w);
      const double lv = (-1.0 - lw * f[1]) / f[0];
      level_lambda[k] = {lv, lw};
      if (k > 0) {
        const double dw = 1e-3 * w;
        const double dfdw =
            (sys.LevelRunRhs(h0, v, w + dw)[0] - sys.LevelRunRhs(h0, v, w - dw)[0]) / (2 * dw);
        lw += lv * dfdw * (level[k].first - level[k - 1].first);
      }
    }
    if (!level.empty()) {
      result.initial_lambda_speed = level_lambda[0][0];
      result.initial_lambda_weight = level_lambda[0][1];
    } else {
      result.initial_lambda_speed = nodes[0][kClimbLambdaV];
      result.initial_lambda_weight = nodes[0][kClimbLambdaW];
    }
  }
  // First-order effect of model variants on t_f: dt_f = integral of
  // lambda^T (f_variant - f) at the optimal control (the minimized H's
  // envelope property), on the free arc and on the level run (where the
  // variant's level-flight C_L is used).
  // The model's optimal C_L and rates at every sample, once.
  struct EffectSample {
    double t;
    ClimbVec y;
    double cl;
    Eigen::Vector4d f;
  };
  std::vector<EffectSample> free_samples, level_samples;
  for (const auto& [t, y] : free_arc) {
    const double cl = sys.Cl(y);
    free_samples.push_back({t, y, cl, sys.Rates(y, cl, {})});
  }
  for (size_t k = 0; k < level.size(); ++k) {
    ClimbVec y = ClimbVec::Zero();
    y[kClimbAltitude] = h0;
    y[kClimbSpeed] = level[k].second[0];
    y[kClimbWeight] = level[k].second[1];
    y[kClimbLambdaV] = level_lambda[k][0];
    y[kClimbLambdaW] = level_lambda[k][1];
    const double cl = sys.LevelCl(h0, y[kClimbSpeed], y[kClimbWeight]);
    level_samples.push_back({level[k].first, y, cl, sys.Rates(y, cl, {})});
  }
  auto trapezoid = [](const std::vector<EffectSample>& samples, auto&& integrand) {
    double sum = 0.0, previous = 0.0;
    for (size_t k = 0; k < samples.size(); ++k) {
      const double value = integrand(samples[k]);
      if (k > 0) sum += 0.5 * (samples[k].t - samples[k - 1].t) * (value + previous);
      previous = value;
    }
    return sum;
  };
  auto effect = [&](const ClimbModelVariant& variant) {
    const double free_part = trapezoid(free_samples, [&](const EffectSample& e) {
      return e.y.tail<4>().dot(sys.Rates(e.y, e.cl, variant) - e.f);
    });
    // On the level run the variant flies level too: its C_L from gamma' = 0
    // (Newton with a central-difference slope); h and gamma are held, so
    // only lambda_V and lambda_W weigh the change.
    const double level_part = trapezoid(level_samples, [&](const EffectSample& e) {
      double clv = e.cl;
      for (int it = 0; it < 20; ++it) {
        const double d = 1e-6;
        const double r = sys.Rates(e.y, clv, variant)[2];
        const double dr =
            (sys.Rates(e.y, clv + d, variant)[2] - sys.Rates(e.y, clv - d, variant)[2]) / (2 * d);
        const double step = r / dr;
        clv -= step;
        if (std::abs(step) <= 1e-14 * std::abs(clv)) break;
      }
      const Eigen::Vector4d df = sys.Rates(e.y, clv, variant) - e.f;
      return e.y[kClimbLambdaV] * df[1] + e.y[kClimbLambdaW] * df[3];
    });
    return free_part + level_part;
  };
  ClimbModelVariant body;
  body.body_axis_thrust = true;
  ClimbModelVariant sphere;
  sphere.spherical_earth = true;
  ClimbModelVariant geometric;
  geometric.geometric_altitude = true;
  ClimbModelVariant psopt;
  psopt.body_axis_thrust = psopt.spherical_earth = psopt.geometric_altitude = true;
  result.model_effects = {{"thrust along the body axis (T cos(alpha), T sin(alpha))", effect(body)},
                          {"spherical earth (PSOPT mu, Re)", effect(sphere)},
                          {"altitude geometric (atmosphere at geopotential h Re/(Re+h))",
                           effect(geometric)},
                          {"all three (PSOPT's model)", effect(psopt)}};
  result.rhs_evaluations = s.rhs;
  result.jacobian_evaluations = s.jac;
  result.integration_steps = s.steps;
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace gtgen::core
