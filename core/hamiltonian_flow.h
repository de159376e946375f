// The flow of a minimized Hamiltonian H*(y), y = (x, lambda) with n = N/2
// states x and their costates lambda:
//   dx/dt = dH*/dlambda,  dlambda/dt = -dH*/dx,
// and its Jacobian from the Hessian of H*, both by forward automatic
// differentiation (autodiff.h) of the system's one templated Hamiltonian
// (`template <typename T> T Hamiltonian(const T* y) const`). Written once for
// every system (dynamics.h: StateEulerSystem, VariableMassSystem); a system's
// Rhs / RhsAndJacobian / ClGradient forward here.
// Thread-safe: pure functions of a const system.
#ifndef GTGEN_CORE_HAMILTONIAN_FLOW_H_
#define GTGEN_CORE_HAMILTONIAN_FLOW_H_

#include <Eigen/Core>

#include "core/autodiff.h"

namespace gtgen::core {

// dy/dt = (dH*/dlambda, -dH*/dx) from the gradient of H*.
template <int N>
Eigen::Matrix<double, N, 1> SymplecticGradient(const Eigen::Matrix<double, N, 1>& grad) {
  constexpr int n = N / 2;
  Eigen::Matrix<double, N, 1> rhs;
  rhs.template head<n>() = grad.template tail<n>();
  rhs.template tail<n>() = -grad.template head<n>();
  return rhs;
}

// y as independent variables of first-order AD.
template <int N>
void SeedGradient(const Eigen::Matrix<double, N, 1>& y, AdGradient<N>* ya) {
  for (int i = 0; i < N; ++i) ya[i] = AdGradient<N>(y[i], Eigen::Matrix<double, N, 1>::Unit(i));
}

// dy/dt of `system` at y.
template <class System, int N = System::kDim>
Eigen::Matrix<double, N, 1> HamiltonianRhs(const System& system,
                                           const Eigen::Matrix<double, N, 1>& y) {
  AdGradient<N> ya[N];
  SeedGradient<N>(y, ya);
  return SymplecticGradient<N>(system.Hamiltonian(ya).derivatives());
}

// dy/dt and d(dy/dt)/dy of `system` at y (the Hessian of H*, rearranged).
template <class System, int N = System::kDim>
void HamiltonianRhsAndJacobian(const System& system, const Eigen::Matrix<double, N, 1>& y,
                               Eigen::Matrix<double, N, 1>* rhs,
                               Eigen::Matrix<double, N, N>* jacobian) {
  constexpr int n = N / 2;
  using Inner = AdGradient<N>;
  AdHessian<N> ya[N];
  for (int i = 0; i < N; ++i) {
    ya[i].value() = Inner(y[i], Eigen::Matrix<double, N, 1>::Unit(i));
    ya[i].derivatives() = Eigen::Matrix<Inner, N, 1>::Constant(
        Inner(0.0, Eigen::Matrix<double, N, 1>::Zero()));
    ya[i].derivatives()(i) = Inner(1.0, Eigen::Matrix<double, N, 1>::Zero());
  }
  const AdHessian<N> h = system.Hamiltonian(ya);
  Eigen::Matrix<double, N, 1> grad;
  Eigen::Matrix<double, N, N> hess;
  for (int i = 0; i < N; ++i) {
    grad[i] = h.derivatives()(i).value();
    hess.row(i) = h.derivatives()(i).derivatives().transpose();
  }
  *rhs = SymplecticGradient<N>(grad);
  jacobian->template topRows<n>() = hess.template bottomRows<n>();
  jacobian->template bottomRows<n>() = -hess.template topRows<n>();
}

// d C_L / d y of the optimal (clamped) C_L, from the system's templated
// `template <typename T> T OptimalClAt(const T* y) const`.
template <class System, int N = System::kDim>
Eigen::Matrix<double, N, 1> OptimalClGradient(const System& system,
                                              const Eigen::Matrix<double, N, 1>& y) {
  AdGradient<N> ya[N];
  SeedGradient<N>(y, ya);
  return system.OptimalClAt(ya).derivatives();
}

}  // namespace gtgen::core

#endif  // GTGEN_CORE_HAMILTONIAN_FLOW_H_
