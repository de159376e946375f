// Forward automatic differentiation types used to derive the state-Euler
// system and its Jacobian from one templated Hamiltonian (DESIGN.md §3).
//
//   Ad1 = first derivatives with respect to the 6-vector y = (E, h, gamma,
//         lambda_E, lambda_h, lambda_gamma);
//   Ad2 = Ad1 nested once more: value, gradient and Hessian;
//   Ad1x8, Ad2x8 = the same for the 8-vector of the variable-mass system.
//
// Eigen's AutoDiffScalar lacks atan(); it is added here for any nesting depth.
// Value(x) strips all derivative layers (for interval search in splines).
#ifndef GTGEN_CORE_AUTODIFF_H_
#define GTGEN_CORE_AUTODIFF_H_

#include <cmath>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

namespace Eigen {
template <typename DerType>
inline AutoDiffScalar<typename internal::remove_all<DerType>::type::PlainObject>
atan(const AutoDiffScalar<DerType>& x) {
  using std::atan;
  using Plain = typename internal::remove_all<DerType>::type::PlainObject;
  using S = typename internal::traits<Plain>::Scalar;
  const S v = x.value();
  return AutoDiffScalar<Plain>(atan(v), Plain(x.derivatives() * (S(1.0) / (S(1.0) + v * v))));
}
}  // namespace Eigen

namespace gtgen::core {

// First derivatives with respect to an N-vector, and those nested once more
// (value, gradient and Hessian), for a system of any dimension N.
template <int N>
using AdGradient = Eigen::AutoDiffScalar<Eigen::Matrix<double, N, 1>>;
template <int N>
using AdHessian = Eigen::AutoDiffScalar<Eigen::Matrix<AdGradient<N>, N, 1>>;

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Ad1 = AdGradient<6>;
using Ad1Vec6 = Eigen::Matrix<Ad1, 6, 1>;
using Ad2 = AdHessian<6>;
// The same for the 8-vector of the variable-mass system (dynamics.h).
using Vec8 = Eigen::Matrix<double, 8, 1>;
using Mat8 = Eigen::Matrix<double, 8, 8>;
using Ad1x8 = AdGradient<8>;
using Ad1x8Vec8 = Eigen::Matrix<Ad1x8, 8, 1>;
using Ad2x8 = AdHessian<8>;

inline double Value(double x) { return x; }
template <typename Der>
inline double Value(const Eigen::AutoDiffScalar<Der>& x) {
  return Value(x.value());
}

}  // namespace gtgen::core

#endif  // GTGEN_CORE_AUTODIFF_H_
