// The state-Euler system of 3-D climb-dash flight (DESIGN-3D.md, report
// §2.10, the point-mass model of report eqs. 5-1...5-7 with constant weight and
// thrust along the path; the symmetric system is dynamics.h).
//
// Frame: flat earth, x along the final heading, y to its right (x north,
// y east, z down); heading chi from x towards y, so chi_f = 0 and the
// heading-to-go is psi = chi_f - chi = -chi (psi > 0: the final heading lies to
// the right; a right bank, mu > 0, raises chi and reduces psi).
//
// y = (E, h, gamma, chi, lambda_E, lambda_h, lambda_gamma, lambda_chi), units
// in TurningStateIndex. Control: the lift vector u = (u_v, u_h) =
// C_L (cos mu, sin mu), so C_L = |u| and mu = atan2(u_h, u_v) (polar (C_L, mu)
// is singular at C_L = 0 and jumps by pi where C_L changes sign; it is derived
// for display only). With V = sqrt(2 g (E - h)), q = rho V^2 / 2, M = V / a(h),
// Q = q S / W (StateEulerSystem::Flight: the same atmosphere, aerodynamics and
// thrust):
//   dE/dt     = V (T - D) / W,   D = q S (C_D0(M) + K(M) (u_v^2 + u_h^2))
//   dh/dt     = V sin(gamma)
//   dgamma/dt = (g / V) (Q u_v - cos(gamma))
//   dchi/dt   = g Q u_h / (V cos(gamma))
//   dx/dt     = V cos(gamma) cos(chi),   dy/dt = V cos(gamma) sin(chi)
// x and y enter no right-hand side: they are quadratures outside the shooting
// vector (IntegrateWithGroundTrack). Maximum range x(t_f) at fixed t_f:
// lambda_x = -1; y(t_f) free: lambda_y = 0. Hamiltonian
//   H = lambda_E dE/dt + lambda_h dh/dt + lambda_gamma dgamma/dt
//       + lambda_chi dchi/dt - V cos(gamma) cos(chi).
// H is quadratic in u with the coefficient -lambda_E V Q K on both components
// (> 0 where lambda_E < 0: Legendre-Clebsch), so its unconstrained minimum is
//   u_v = g lambda_gamma / (2 K lambda_E V^2),
//   u_h = g lambda_chi / (2 K lambda_E V^2 cos(gamma)),
// and under |u| <= C_b(E, h) = min(C_Lmax(M), n_max W / (q S)) (the second
// term only for an aircraft with limits.max_load_factor = n_max) the exact
// minimizer is the radial projection u <- u C_b / |u| (H = a |u - u°|^2 + c
// with a > 0: the nearest point of the disk). With u substituted, H*(y) is the
// minimized Hamiltonian: dx/dt = dH*/dlambda, dlambda/dt = -dH*/dx, and the
// Jacobian from its Hessian, by nested forward AD of the one templated H*
// (autodiff.h), as for the symmetric system.
//
// Boundary conditions (ShootingSolverT<TurningSystem>, t_0 = 0, t_f fixed):
//   t_0: (E, h, gamma, chi) = (E_0, h_0, gamma_0, -psi_0) given, lambda free;
//   t_f: (E, h, gamma, chi) = (E_d, h_d, 0, 0) fixed (the dash point, on the
//        final heading), lambda free (lambda_chi(t_f) is the multiplier of the
//        fixed final heading); x(t_f) maximized, y(t_f) free.
// First integrals: H (autonomous, t_f fixed), and lambda_chi + y
// (dlambda_chi/dt = -dH/dchi = -V cos(gamma) sin(chi) = -dy/dt; rotation
// invariance), so lambda_chi(t) = lambda_chi(t_f) + y(t_f) - y(t).
// Invariant subspace chi = lambda_chi = 0: u_h = 0 there and the first six
// components follow the symmetric system exactly (the same floating-point
// operations; Embed, SymmetricPart) wherever the load limit does not bind
// (|C_L| < n_max W / (q S); the symmetric system has no load limit).
// Valid domain: E - h > 1 ft, cos(gamma) > kMinCosPathAngle (dchi/dt divides by
// it), every component finite; callers check Valid() first, and the shooting
// solver stops an arc where lambda_E >= 0 (u would maximize H).
// Thread-safe: const methods only; the aircraft must outlive the system.
#ifndef GTGEN_CORE_TURNING_DYNAMICS_H_
#define GTGEN_CORE_TURNING_DYNAMICS_H_

#include <array>
#include <cmath>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/autodiff.h"
#include "core/dynamics.h"
#include "core/units.h"

namespace gtgen::core {

// Layout of the 8-vector y of the 3-D system (units per slot).
enum TurningStateIndex : int {
  kTurnEnergy = 0,       // E [ft]
  kTurnAltitude = 1,     // h [ft]
  kTurnPathAngle = 2,    // gamma [rad]
  kTurnHeading = 3,      // chi [rad], from the final heading, positive to the right
  kTurnLambdaE = 4,      // lambda_E [range ft / energy ft]
  kTurnLambdaH = 5,      // lambda_h [1] (range ft / ft)
  kTurnLambdaGamma = 6,  // lambda_gamma [ft/rad]
  kTurnLambdaChi = 7,    // lambda_chi [ft/rad]; = y(t_f) - y(t) + lambda_chi(t_f)
};

// Smallest cos(gamma) of the valid domain (|gamma| < 87.1 deg).
inline constexpr double kMinCosPathAngle = 0.05;

class TurningSystem {
 public:
  // Shape for the shooting solver (shooting.h).
  static constexpr int kDim = 8;
  static constexpr int kStates = 4;
  static constexpr int kLambdaEIndex = kTurnLambdaE;
  static constexpr std::array<int, kStates> kTerminalIndex = {kTurnEnergy, kTurnAltitude,
                                                             kTurnPathAngle, kTurnHeading};
  using Vec = Vec8;
  using Mat = Mat8;

  // The load limit is aircraft.limits().max_load_factor (0: none).
  explicit TurningSystem(const Aircraft& aircraft)
      : base_(aircraft), max_load_factor_(aircraft.limits().max_load_factor) {}

  const Aircraft& aircraft() const { return base_.aircraft(); }
  const StateEulerSystem& symmetric() const { return base_; }
  double max_load_factor() const { return max_load_factor_; }

  // The bound C_b = min(C_Lmax(M), n_max W / (q S)) on |u| at a flight point.
  template <typename T>
  T LiftBound(const FlightPoint<T>& p) const {
    if (max_load_factor_ > 0.0) {
      const T load = max_load_factor_ * aircraft().weight_lbf() /
                     (p.qbar_psf * aircraft().wing_area_ft2());
      if (Value(load) < Value(p.cl_max)) return load;
    }
    return p.cl_max;
  }

  // The minimizing lift vector (u_v, u_h) at y (radial projection onto the
  // disk |u| <= C_b). The projection divides by the larger component, so that
  // at u_h = 0 it is +-C_b with the derivatives of C_b, bit for bit as the
  // symmetric clamp (MinimizingCl).
  template <typename T>
  void OptimalLift(const T* y, const FlightPoint<T>& p, T* u_v, T* u_h) const {
    using std::cos;
    using std::sqrt;
    *u_v = UnconstrainedCl(y[kTurnLambdaE], y[kTurnLambdaGamma], p);
    *u_h = UnconstrainedCl(y[kTurnLambdaE], y[kTurnLambdaChi], p) / cos(y[kTurnPathAngle]);
    const double av = std::abs(Value(*u_v)), ah = std::abs(Value(*u_h));
    const T bound = LiftBound(p);
    if (!(std::hypot(av, ah) > Value(bound))) return;
    if (av >= ah) {
      const T r = *u_h / *u_v;
      const T e_v = (Value(*u_v) > 0.0 ? 1.0 : -1.0) / sqrt(1.0 + r * r);
      *u_v = bound * e_v;
      *u_h = bound * (e_v * r);
    } else {
      const T r = *u_v / *u_h;
      const T e_h = (Value(*u_h) > 0.0 ? 1.0 : -1.0) / sqrt(1.0 + r * r);
      *u_h = bound * e_h;
      *u_v = bound * (e_h * r);
    }
  }

  // H(x, lambda, u) for a given lift vector: the symmetric H at C_L = u_v
  // (StateEulerHamiltonian: thrust, drag K u_v^2, lift, -V cos(gamma)) plus
  // the horizontal lift's drag and turn rate and the heading's range term
  // -V cos(gamma) (cos(chi) - 1) = 2 V cos(gamma) sin^2(chi / 2); the added
  // terms are exact zeros at chi = lambda_chi = 0.
  template <typename T>
  T HamiltonianAt(const T* y, const FlightPoint<T>& p, const T& u_v, const T& u_h) const {
    using std::cos;
    using std::sin;
    const double weight_lbf = aircraft().weight_lbf();
    const double area_ft2 = aircraft().wing_area_ft2();
    const T& v = p.speed_ft_s;
    T h = StateEulerHamiltonian(y[kTurnLambdaE], y[kTurnLambdaH], y[kTurnLambdaGamma],
                                y[kTurnPathAngle], weight_lbf, p, u_v, area_ft2);
    const T q_ratio = p.qbar_psf * area_ft2 / weight_lbf;  // Q = q S / W [1/C_L]
    const T cos_gamma = cos(y[kTurnPathAngle]);
    const T half = sin(0.5 * y[kTurnHeading]);
    const T lateral = q_ratio * u_h *
                      (y[kTurnLambdaChi] * kGravityFtPerS2 / (v * cos_gamma) -
                       y[kTurnLambdaE] * v * p.k * u_h);
    return h + lateral + 2.0 * v * cos_gamma * half * half;
  }

  // The minimized Hamiltonian H*(y).
  template <typename T>
  T Hamiltonian(const T* y) const {
    const FlightPoint<T> p = base_.Flight(y[kTurnEnergy], y[kTurnAltitude]);
    T u_v, u_h;
    OptimalLift(y, p, &u_v, &u_h);
    return HamiltonianAt(y, p, u_v, u_h);
  }

  double Hamiltonian(const Vec8& y) const { return Hamiltonian<double>(y.data()); }
  // (u_v, u_h) with the optimal control.
  Eigen::Vector2d Lift(const Vec8& y) const;
  // C_L = |u| >= 0 and the bank angle mu = atan2(u_h, u_v) [rad] (display).
  double Cl(const Vec8& y) const { return Lift(y).norm(); }
  double BankAngle(const Vec8& y) const;
  // Load factor n = q S |u| / W.
  double LoadFactor(const Vec8& y) const;
  // d(u_v, u_h)/dy (2 x 8) with the optimal control.
  Eigen::Matrix<double, 2, 8> LiftJacobian(const Vec8& y) const;
  // (dx/dt, dy/dt) [ft/s] at y.
  static Eigen::Vector2d GroundVelocity(const Vec8& y);

  // dy/dt. Thread-safe.
  Vec8 Rhs(const Vec8& y) const;
  // dy/dt and its Jacobian d(dy/dt)/dy.
  void RhsAndJacobian(const Vec8& y, Vec8* rhs, Mat8* jacobian) const;

  // E - h > 1 ft, cos(gamma) > kMinCosPathAngle, all components finite.
  static bool Valid(const Vec8& y);

  // The symmetric 6-vector embedded with heading chi and lambda_chi, and back.
  static Vec8 Embed(const Vec6& y, double chi_rad = 0.0, double lambda_chi = 0.0);
  static Vec6 SymmetricPart(const Vec8& y);
  // Shooting scales (ShootingOptionsT<8>::scale): the symmetric ones (e.g.
  // nominal.h ShootingScale) and chi [rad], lambda_chi [ft/rad]. Used for the
  // F-4 (turning_family_test.cc): chi 1 rad (as gamma) and lambda_chi V_d^2 / g
  // (~1e5 ft; lambda_chi is the cross-range still to fly, |lambda_chi| <= 7.2e3
  // ft at psi = 30 deg mid-table): the scaled residual tolerance 1e-10 is then
  // 1e-5 ft/rad, above the integration error of lambda_chi (rtol 1e-11 times
  // ~7e3 ft); a scale of 1 would ask for 1e-10 ft/rad, below it.
  static Vec8 Scale(const Vec6& symmetric, double chi_rad, double lambda_chi);

 private:
  StateEulerSystem base_;
  double max_load_factor_;
};

// One sample of an integration with the ground track.
struct TurningSample {
  double t_s = 0.0;
  Vec8 y = Vec8::Zero();
  double x_ft = 0.0;  // range along the final heading flown since t0
  double y_ft = 0.0;  // cross-range flown since t0 (to the right)
};

// Integrates y from (t0_s, y0) to t1_s with the ground track (x, y) as two
// quadratures beside the system (CVODES, rtol, atol = rtol * scale for y and
// rtol * 1e5 ft for x, y), starting at x = y = 0. `samples` (optional)
// receives every internal step, t0 included; returns the end sample. Errors:
// the integrator's (INTERNAL naming the CVODES call and t; also where the
// path leaves the valid domain or lambda_E reaches 0, or after 50000 steps),
// INVALID_ARGUMENT if y0 is not Valid.
absl::StatusOr<TurningSample> IntegrateWithGroundTrack(const TurningSystem& system, double t0_s,
                                                       const Vec8& y0, double t1_s, double rtol,
                                                       const Vec8& scale,
                                                       std::vector<TurningSample>* samples =
                                                           nullptr);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_TURNING_DYNAMICS_H_
