// Central-difference checks of a system's flow (core/hamiltonian_flow.h), one
// for every system: the right-hand side against the symplectic gradient of
// H*, the AD Jacobian against central differences of the right-hand side, and
// the C_L gradient against central differences of C_L.
//
// Differences are taken in scaled coordinates: component j is stepped by
// rel_step * scale[j], and errors are compared in the same scaled
// coordinates, so one tolerance serves components of different units.
// Test states must sit away from the knots of the aircraft's splines: at a
// knot the third derivative of a cubic spline jumps and a central quotient of
// the Jacobian is only O(step) accurate.
#ifndef GTGEN_TESTS_TESTING_FLOW_CHECKS_H_
#define GTGEN_TESTS_TESTING_FLOW_CHECKS_H_

#include <algorithm>
#include <cmath>

#include <Eigen/Core>
#include <gtest/gtest.h>

namespace gtgen::testing {

template <class System>
using FlowVec = Eigen::Matrix<double, System::kDim, 1>;
template <class System>
using FlowMat = Eigen::Matrix<double, System::kDim, System::kDim>;

// dy/dt = (dH/dlambda, -dH/dx) with dH/dy by central differences; each scaled
// component within `tolerance * h_scale` (h_scale: the size of H).
template <class System>
void ExpectRhsIsSymplecticGradient(const System& system, const FlowVec<System>& y,
                                   const FlowVec<System>& scale, double rel_step,
                                   double tolerance, double h_scale) {
  constexpr int N = System::kDim;
  constexpr int n = N / 2;
  FlowVec<System> grad_fd;
  for (int j = 0; j < N; ++j) {
    const FlowVec<System> d = FlowVec<System>::Unit(j) * rel_step * scale[j];
    grad_fd[j] = (system.Hamiltonian(FlowVec<System>(y + d)) -
                  system.Hamiltonian(FlowVec<System>(y - d))) /
                 (2.0 * d[j]);
  }
  FlowVec<System> expected;
  expected.template head<n>() = grad_fd.template tail<n>();
  expected.template tail<n>() = -grad_fd.template head<n>();
  const FlowVec<System> rhs = system.Rhs(y);
  for (int i = 0; i < N; ++i) {
    // Component i of the Rhs is the derivative of H with respect to y_k, k = i +- n.
    const int k = i < n ? i + n : i - n;
    EXPECT_NEAR(rhs[i] * scale[k], expected[i] * scale[k], tolerance * h_scale)
        << "component " << i << " (dH/dy_" << k << ")";
  }
}

// RhsAndJacobian's right-hand side equals Rhs to `rel_tolerance`.
template <class System>
void ExpectRhsAndJacobianRhsEqualsRhs(const System& system, const FlowVec<System>& y,
                                      double rel_tolerance) {
  FlowVec<System> rhs;
  FlowMat<System> jac;
  system.RhsAndJacobian(y, &rhs, &jac);
  const FlowVec<System> rhs1 = system.Rhs(y);
  for (int i = 0; i < System::kDim; ++i) {
    EXPECT_NEAR(rhs[i], rhs1[i], rel_tolerance * (std::abs(rhs1[i]) + 1e-300))
        << "component " << i;
  }
}

// The scaled Jacobian diag(1/s) J diag(s) against central differences of Rhs:
// each entry within rel_tolerance of itself plus abs_tolerance of the largest.
// Returns the Jacobian for system-specific checks.
template <class System>
FlowMat<System> ExpectJacobianMatchesCentralDifferences(const System& system,
                                                        const FlowVec<System>& y,
                                                        const FlowVec<System>& scale,
                                                        double rel_step, double rel_tolerance,
                                                        double abs_tolerance) {
  constexpr int N = System::kDim;
  FlowVec<System> rhs;
  FlowMat<System> jac;
  system.RhsAndJacobian(y, &rhs, &jac);
  FlowMat<System> jac_fd;
  for (int j = 0; j < N; ++j) {
    const FlowVec<System> d = FlowVec<System>::Unit(j) * rel_step * scale[j];
    jac_fd.col(j) =
        (system.Rhs(FlowVec<System>(y + d)) - system.Rhs(FlowVec<System>(y - d))) / (2.0 * d[j]);
  }
  const FlowMat<System> scaled = scale.cwiseInverse().asDiagonal() * jac * scale.asDiagonal();
  const FlowMat<System> scaled_fd =
      scale.cwiseInverse().asDiagonal() * jac_fd * scale.asDiagonal();
  const double largest = scaled.cwiseAbs().maxCoeff();
  EXPECT_GT(largest, 0.0);
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      EXPECT_NEAR(scaled(i, j), scaled_fd(i, j),
                  rel_tolerance * std::abs(scaled(i, j)) + abs_tolerance * largest)
          << "entry (" << i << ", " << j << ")";
    }
  }
  return jac;
}

// ClGradient against central differences of Cl, per scaled component,
// relative to max(|C_L|, the largest scaled component). Returns the gradient.
template <class System>
FlowVec<System> ExpectClGradientMatchesCentralDifferences(const System& system,
                                                          const FlowVec<System>& y,
                                                          const FlowVec<System>& scale,
                                                          double rel_step, double tolerance) {
  constexpr int N = System::kDim;
  const FlowVec<System> grad = system.ClGradient(y);
  FlowVec<System> grad_fd;
  for (int j = 0; j < N; ++j) {
    const FlowVec<System> d = FlowVec<System>::Unit(j) * rel_step * scale[j];
    grad_fd[j] = (system.Cl(FlowVec<System>(y + d)) - system.Cl(FlowVec<System>(y - d))) /
                 (2.0 * d[j]);
  }
  const double size =
      std::max(std::abs(system.Cl(y)), grad.cwiseProduct(scale).cwiseAbs().maxCoeff());
  for (int j = 0; j < N; ++j) {
    EXPECT_NEAR(grad[j] * scale[j], grad_fd[j] * scale[j], tolerance * size)
        << "component " << j;
  }
  return grad;
}

}  // namespace gtgen::testing

#endif  // GTGEN_TESTS_TESTING_FLOW_CHECKS_H_
