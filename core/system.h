// The systems a gain-table job is solved in, and the one place that maps a
// job to its system. Everything above the dynamics (nominal_solve.h,
// neighbor_solve.h, table_reduction.h, result_json.h) is written once for
// every system against this header.
//
// A System (the concept ShootingSolverT<System> and the job code use):
//   kDim, kStates (y = (x, lambda), n = kStates = kDim / 2), kLambdaEIndex,
//   kTerminalIndex (the components of y fixed at t_f), Vec / Mat;
//   template <typename T> T Hamiltonian(const T* y) const  (H* minimized over
//   the control; Rhs / RhsAndJacobian / ClGradient come from it by AD,
//   hamiltonian_flow.h), Cl(y), LoadFactor(y), static Valid(y), aircraft().
// and a JobSystem<System> specialization below: its kind, the scales of its
// shooting vector, its boundary values from a nominal's dash point and lift-off.
// Adding a system (the 3-D one) means: the class, a SystemKind, a JobSystem
// specialization, and one case in VisitSystem.
// Thread-safe: types and pure functions.
#ifndef GTGEN_CORE_SYSTEM_H_
#define GTGEN_CORE_SYSTEM_H_

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/dynamics.h"
#include "core/envelope.h"
#include "core/mass_nominal.h"
#include "core/nominal.h"
#include "core/problem_options.h"
#include "core/shooting.h"

namespace gtgen::core {

enum class SystemKind {
  kConstantWeight = 0,  // StateEulerSystem: y = (E, h, gamma, lambda_E, lambda_h, lambda_gamma)
  kVariableMass = 1,    // VariableMassSystem: y = (E, h, gamma, W, lambda_E, ..., lambda_W)
  // TurningSystem (turning_dynamics.h): y = (E, h, gamma, chi, lambda_E, ..., lambda_chi).
  // The 3-D lattice's solves (heading_lattice.h); its nominal is a
  // constant-weight one, so no job is solved in it alone (SystemOf never
  // returns it).
  kTurning = 2,
};
// "constant_weight", "variable_mass", "turning": the `system` field of result documents.
const char* SystemName(SystemKind kind);
// INVALID_ARGUMENT naming the field `system` for an unknown name.
absl::StatusOr<SystemKind> SystemKindFromName(const std::string& name);
// Components of y: 6 or 8.
int SystemDimension(SystemKind kind);
// The system a job of these options is solved in.
inline SystemKind SystemOf(const ProblemOptions& options) {
  return options.variable_mass ? SystemKind::kVariableMass : SystemKind::kConstantWeight;
}

// A shooting solution of any system (node vectors of SystemDimension
// components): what results hold, so that one result type serves every system.
using AnySolution = ShootingSolutionT<Eigen::Dynamic>;

template <int N>
AnySolution ToAnySolution(const ShootingSolutionT<N>& s) {
  AnySolution out;
  out.node_times_s = s.node_times_s;
  out.nodes.assign(s.nodes.begin(), s.nodes.end());
  return out;
}
// Requires every node to have N components (checked by the JSON readers).
template <int N>
ShootingSolutionT<N> ToFixedSolution(const AnySolution& s) {
  ShootingSolutionT<N> out;
  out.node_times_s = s.node_times_s;
  out.nodes.reserve(s.nodes.size());
  for (const Eigen::VectorXd& y : s.nodes) out.nodes.emplace_back(y);
  return out;
}
template <class To, class From>
std::vector<To> ConvertAll(const std::vector<From>& in) {
  return std::vector<To>(in.begin(), in.end());
}

// The per-system facts of a job.
template <class System>
struct JobSystem;

template <>
struct JobSystem<StateEulerSystem> {
  static constexpr SystemKind kKind = SystemKind::kConstantWeight;
  static constexpr bool kWeightIsState = false;
  static Vec6 Scale(const DashPoint& dash, double /*initial_weight_lbf*/) {
    return ShootingScale(dash);
  }
  // x(t_0) = (E_0, h_0, 0): level flight at the terrain at the lift-off energy.
  static Eigen::Vector3d Initial(double liftoff_energy_ft, double terrain_ft,
                                 double /*initial_weight_lbf*/) {
    return Eigen::Vector3d(liftoff_energy_ft, terrain_ft, 0.0);
  }
  // x(t_f) = the dash point's (E_d, h_d, 0).
  static Eigen::Vector3d Final(const DashPoint& dash) {
    return Eigen::Vector3d(dash.energy_ft, dash.altitude_ft, 0.0);
  }
};

template <>
struct JobSystem<VariableMassSystem> {
  static constexpr SystemKind kKind = SystemKind::kVariableMass;
  static constexpr bool kWeightIsState = true;
  static Vec8 Scale(const DashPoint& dash, double initial_weight_lbf) {
    return MassShootingScale(dash, initial_weight_lbf);
  }
  // x(t_0) = (E_0, h_0, 0, W_0).
  static Eigen::Vector4d Initial(double liftoff_energy_ft, double terrain_ft,
                                 double initial_weight_lbf) {
    return Eigen::Vector4d(liftoff_energy_ft, terrain_ft, 0.0, initial_weight_lbf);
  }
  // (E, h, gamma)(t_f) of the dash point and lambda_W(t_f) = 0 (final weight free).
  static Eigen::Vector4d Final(const DashPoint& dash) {
    return Eigen::Vector4d(dash.energy_ft, dash.altitude_ft, 0.0, 0.0);
  }
};

// Calls f(system) with the system of `kind` for `aircraft` (which must
// outlive the call) and returns what f returns: the one switch over systems.
template <class F>
decltype(auto) VisitSystem(SystemKind kind, const Aircraft& aircraft, F&& f) {
  switch (kind) {
    case SystemKind::kVariableMass:
      return std::forward<F>(f)(VariableMassSystem(aircraft));
    case SystemKind::kConstantWeight:
    case SystemKind::kTurning:  // no job's nominal is solved in it (SystemOf)
      break;
  }
  return std::forward<F>(f)(StateEulerSystem(aircraft));
}

}  // namespace gtgen::core

#endif  // GTGEN_CORE_SYSTEM_H_
