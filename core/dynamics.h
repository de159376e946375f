// The state-Euler system of symmetric climb-dash flight (DESIGN.md §3).
//
// States x = (E, h, gamma) [ft, ft, rad], costates lambda = (lambda_E,
// lambda_h, lambda_gamma), lambda_x = -1 (maximum range at fixed t_f):
//   V = sqrt(2 g (E - h)), q = rho V^2 / 2, M = V / a(h), L = q S C_L,
//   D = q S (C_D0(M) + K(M) C_L^2), W constant, throttle 1,
//   H = lambda_E V (T - D)/W + lambda_h V sin(gamma)
//       + lambda_gamma (g/V)(L/W - cos(gamma)) - V cos(gamma),
//   C_L = lambda_gamma g / (2 K lambda_E V^2), clamped to [-C_Lmax, C_Lmax]
//   (minimum of H over C_L; needs lambda_E < 0).
// With C_L substituted, H*(y) is the minimized Hamiltonian of y = (x, lambda);
//   dx/dt = dH*/dlambda, dlambda/dt = -dH*/dx
// (the total derivative is right both on and off the C_Lmax bound), and the
// Jacobian of the system is built from the Hessian of H*. Both come from
// forward automatic differentiation of the one templated function H*.
// Valid while E > h (V > 0); callers check Valid() first.
// Thread-safe: const methods only; the aircraft must outlive the system.
#ifndef GTGEN_CORE_DYNAMICS_H_
#define GTGEN_CORE_DYNAMICS_H_

#include <array>
#include <cmath>

#include "core/aircraft.h"
#include "core/atmosphere.h"
#include "core/autodiff.h"
#include "core/hamiltonian_flow.h"
#include "core/units.h"

namespace gtgen::core {

// Layout of the 6-vector y (units per slot).
enum StateIndex : int {
  kEnergy = 0,       // E [ft]
  kAltitude = 1,     // h [ft]
  kPathAngle = 2,    // gamma [rad]
  kLambdaE = 3,      // lambda_E [range ft / energy ft]
  kLambdaH = 4,      // lambda_h [1]  (range ft / ft)
  kLambdaGamma = 5,  // lambda_gamma [ft/rad]
};

// Point-mass flight quantities at one state for a given C_L.
template <typename T>
struct FlightPoint {
  T speed_ft_s, rho_slug_ft3, a_ft_s, mach, qbar_psf, cd0, k, cl_max, thrust_lbf;
};

// The stationary point of H in C_L, lambda_gamma g / (2 K lambda_E V^2),
// without the bound (also the vertical lift component of the 3-D system,
// turning_dynamics.h, whose embedding at zero heading relies on the same bits).
template <typename T>
T UnconstrainedCl(const T& lambda_e, const T& lambda_gamma, const FlightPoint<T>& p) {
  return lambda_gamma * kGravityFtPerS2 / (2.0 * p.k * lambda_e * p.speed_ft_s * p.speed_ft_s);
}

// The minimizing C_L = lambda_gamma g / (2 K lambda_E V^2), clamped to
// +-C_Lmax (both systems: the weight cancels in dH/dC_L = 0).
template <typename T>
T MinimizingCl(const T& lambda_e, const T& lambda_gamma, const FlightPoint<T>& p) {
  T cl = UnconstrainedCl(lambda_e, lambda_gamma, p);
  if (Value(cl) > Value(p.cl_max)) cl = p.cl_max;
  if (Value(cl) < -Value(p.cl_max)) cl = -p.cl_max;
  return cl;
}

// H of the state-Euler system for a given C_L at weight `weight` [lbf] (a
// constant or the variable-mass state), without the fuel term.
template <typename T, typename Weight>
T StateEulerHamiltonian(const T& lambda_e, const T& lambda_h, const T& lambda_gamma,
                        const T& gamma, const Weight& weight, const FlightPoint<T>& p,
                        const T& cl, double wing_area_ft2) {
  using std::cos;
  using std::sin;
  const T drag = p.qbar_psf * wing_area_ft2 * (p.cd0 + p.k * cl * cl);
  const T lift = p.qbar_psf * wing_area_ft2 * cl;
  const T& v = p.speed_ft_s;
  return lambda_e * v * (p.thrust_lbf - drag) / weight + lambda_h * v * sin(gamma) +
         lambda_gamma * (kGravityFtPerS2 / v) * (lift / weight - cos(gamma)) - v * cos(gamma);
}

class StateEulerSystem {
 public:
  // Shape for the shooting solver (shooting.h): y = (x, lambda) with kStates
  // states, x known at t_0; the terminal conditions fix y[kTerminalIndex[i]].
  static constexpr int kDim = 6;
  static constexpr int kStates = 3;
  static constexpr int kLambdaEIndex = kLambdaE;
  static constexpr std::array<int, kStates> kTerminalIndex = {kEnergy, kAltitude, kPathAngle};
  using Vec = Vec6;
  using Mat = Mat6;

  explicit StateEulerSystem(const Aircraft& aircraft)
      : aircraft_(&aircraft), atmosphere_(&Atmosphere::Standard1976()) {}

  const Aircraft& aircraft() const { return *aircraft_; }

  template <typename T>
  FlightPoint<T> Flight(const T& energy_ft, const T& altitude_ft) const {
    using std::exp;
    using std::sqrt;
    FlightPoint<T> p;
    p.speed_ft_s = sqrt(2.0 * kGravityFtPerS2 * (energy_ft - altitude_ft));
    p.rho_slug_ft3 = exp(atmosphere_->LnDensity(altitude_ft));
    p.a_ft_s = atmosphere_->SpeedOfSound(altitude_ft);
    p.mach = p.speed_ft_s / p.a_ft_s;
    p.qbar_psf = 0.5 * p.rho_slug_ft3 * p.speed_ft_s * p.speed_ft_s;
    p.cd0 = aircraft_->Cd0(p.mach);
    p.k = aircraft_->InducedDragFactor(p.mach);
    p.cl_max = aircraft_->ClMax(p.mach);
    p.thrust_lbf = aircraft_->Thrust(p.mach, altitude_ft, p.rho_slug_ft3, p.a_ft_s);
    return p;
  }

  // The minimizing C_L (clamped to +-C_Lmax) at y.
  template <typename T>
  T OptimalCl(const T* y, const FlightPoint<T>& p) const {
    return MinimizingCl(y[kLambdaE], y[kLambdaGamma], p);
  }

  // H(x, lambda, C_L) for a given C_L.
  template <typename T>
  T HamiltonianAt(const T* y, const FlightPoint<T>& p, const T& cl) const {
    return StateEulerHamiltonian(y[kLambdaE], y[kLambdaH], y[kLambdaGamma], y[kPathAngle],
                                 aircraft_->weight_lbf(), p, cl, aircraft_->wing_area_ft2());
  }

  // The minimized Hamiltonian H*(y).
  template <typename T>
  T Hamiltonian(const T* y) const {
    const FlightPoint<T> p = Flight(y[kEnergy], y[kAltitude]);
    return HamiltonianAt(y, p, OptimalCl(y, p));
  }
  // The optimal C_L at y.
  template <typename T>
  T OptimalClAt(const T* y) const {
    return OptimalCl(y, Flight(y[kEnergy], y[kAltitude]));
  }

  double Hamiltonian(const Vec6& y) const { return Hamiltonian<double>(y.data()); }
  double Cl(const Vec6& y) const;
  // Load factor n = L / W with the optimal C_L.
  double LoadFactor(const Vec6& y) const;
  // d C_L / d y (6-vector) with the optimal C_L.
  Vec6 ClGradient(const Vec6& y) const;

  // dy/dt. Thread-safe.
  Vec6 Rhs(const Vec6& y) const;
  // dy/dt and its Jacobian d(dy/dt)/dy.
  void RhsAndJacobian(const Vec6& y, Vec6* rhs, Mat6* jacobian) const;

  // E - h > 1 ft, all components finite.
  static bool Valid(const Vec6& y);

 private:
  const Aircraft* aircraft_;
  const Atmosphere* atmosphere_;
};

// The state-Euler system with the weight as a state (report §2.11.1):
//   y = (E, h, gamma, W, lambda_E, lambda_h, lambda_gamma, lambda_W)
//   [ft, ft, rad, lbf, 1, 1, ft/rad, ft/lbf],
//   dW/dt = -phi T / Isp  (Isp [s] from the aircraft file, phi the fuel-flow
//   factor: 1 for the aircraft, 0 gives constant weight),
//   H = lambda_E V (T - D)/W + lambda_h V sin(gamma)
//       + lambda_gamma (g/V)(L/W - cos(gamma)) - V cos(gamma) - lambda_W phi T/Isp,
// with W the state instead of the aircraft's weight. The minimizing C_L is the
// constant-weight formula (W cancels in dH/dC_L = 0). Boundary conditions:
// W(t_0) known, lambda_W(t_0) free; W(t_f) free, so lambda_W(t_f) = 0.
// With phi = 0 the (E, h, gamma, lambda) part is the constant-weight system at
// W and lambda_W only rides along (dlambda_W/dt = -dH/dW).
enum MassStateIndex : int {
  kMassEnergy = 0,
  kMassAltitude = 1,
  kMassPathAngle = 2,
  kMassWeight = 3,        // W [lbf]
  kMassLambdaE = 4,
  kMassLambdaH = 5,
  kMassLambdaGamma = 6,
  kMassLambdaW = 7,       // lambda_W [range ft / lbf]
};

class VariableMassSystem {
 public:
  static constexpr int kDim = 8;
  static constexpr int kStates = 4;
  static constexpr int kLambdaEIndex = kMassLambdaE;
  static constexpr std::array<int, kStates> kTerminalIndex = {kMassEnergy, kMassAltitude,
                                                             kMassPathAngle, kMassLambdaW};
  using Vec = Vec8;
  using Mat = Mat8;

  // Requires aircraft.specific_impulse_s() > 0 (checked by the callers that
  // take user input; see pipeline.h ValidateOptions).
  explicit VariableMassSystem(const Aircraft& aircraft, double fuel_flow_factor = 1.0)
      : base_(aircraft), fuel_flow_factor_(fuel_flow_factor) {}

  const Aircraft& aircraft() const { return base_.aircraft(); }
  const StateEulerSystem& constant_weight() const { return base_; }
  double fuel_flow_factor() const { return fuel_flow_factor_; }

  // dW/dt [lbf/s] (negative) at y.
  double WeightRate(const Vec8& y) const;

  template <typename T>
  T OptimalCl(const T* y, const FlightPoint<T>& p) const {
    return MinimizingCl(y[kMassLambdaE], y[kMassLambdaGamma], p);
  }

  template <typename T>
  T HamiltonianAt(const T* y, const FlightPoint<T>& p, const T& cl) const {
    T h = StateEulerHamiltonian(y[kMassLambdaE], y[kMassLambdaH], y[kMassLambdaGamma],
                                y[kMassPathAngle], y[kMassWeight], p, cl,
                                aircraft().wing_area_ft2());
    if (fuel_flow_factor_ != 0.0) {
      h = h - y[kMassLambdaW] * (fuel_flow_factor_ / aircraft().specific_impulse_s()) * p.thrust_lbf;
    }
    return h;
  }

  template <typename T>
  T Hamiltonian(const T* y) const {
    const FlightPoint<T> p = base_.Flight(y[kMassEnergy], y[kMassAltitude]);
    return HamiltonianAt(y, p, OptimalCl(y, p));
  }
  template <typename T>
  T OptimalClAt(const T* y) const {
    return OptimalCl(y, base_.Flight(y[kMassEnergy], y[kMassAltitude]));
  }

  double Hamiltonian(const Vec8& y) const { return Hamiltonian<double>(y.data()); }
  double Cl(const Vec8& y) const;
  double LoadFactor(const Vec8& y) const;  // L / W with W = y[kMassWeight]
  Vec8 ClGradient(const Vec8& y) const;
  Vec8 Rhs(const Vec8& y) const;
  void RhsAndJacobian(const Vec8& y, Vec8* rhs, Mat8* jacobian) const;

  // E - h > 1 ft, W > 0, all components finite.
  static bool Valid(const Vec8& y);

  // (x, lambda) of the constant-weight system <-> this layout.
  static Vec6 ConstantWeightPart(const Vec8& y);
  static Vec8 WithWeight(const Vec6& y, double weight_lbf, double lambda_w);

 private:
  StateEulerSystem base_;
  double fuel_flow_factor_;
};

}  // namespace gtgen::core

#endif  // GTGEN_CORE_DYNAMICS_H_
