// Template definitions of core/spline.h; include core/spline.h, not this file.
//
// Both evaluations find the interval from Value(x) (plain double) and then do
// all arithmetic in T, with doubles on the right of each T operation, so that
// the nested AutoDiffScalar types of core/autodiff.h (Ad1, Ad2) carry exact
// first and second derivatives.
#ifndef GTGEN_CORE_SPLINE_IMPL_H_
#define GTGEN_CORE_SPLINE_IMPL_H_

#include <array>
#include <cassert>

#include "core/autodiff.h"

namespace gtgen::core {

template <typename T>
T CubicSpline::operator()(const T& x) const {
  assert(!empty() && "CubicSpline evaluated before Create()");
  const double xv = Value(x);
  const int last = static_cast<int>(x_.size()) - 1;
  // Linear extrapolation with the end slope (the curvature is zero there).
  if (xv < x_[0]) return (x - x_[0]) * d_[0] + y_[0];
  if (xv > x_[last]) return (x - x_[last]) * d_[last] + y_[last];
  // Inside: y_i + t (d_i + t (m_i / 2 + t (m_{i+1} - m_i) / (6 h_i))), t = x - x_i.
  const int i = Interval(xv);
  const double h = x_[i + 1] - x_[i];
  const double c2 = 0.5 * m_[i];
  const double c3 = (m_[i + 1] - m_[i]) / (6.0 * h);
  const T t = x - x_[i];
  return ((t * c3 + c2) * t + d_[i]) * t + y_[i];
}

namespace internal {

// The non-constant entries (1, 2, 3) of the local cubic basis (1, u, u^2, u^3)
// of interval [lo, hi] of an axis [first, last], evaluated at x. Outside the
// axis the basis is replaced by its linear Taylor extension from the edge,
// which turns the cell polynomial into the linear extrapolation:
//   below first (lo == first): (s, 0, 0),                   s = (x - first)/h;
//   above last  (hi == last):  (1 + s, 1 + 2 s, 1 + 3 s),   s = (x - last)/h.
template <typename T>
std::array<T, 3> LocalCubicBasis(const T& x, double lo, double hi, double first, double last) {
  const double inv_h = 1.0 / (hi - lo);
  const double xv = Value(x);
  if (xv < first) {
    const T s = (x - first) * inv_h;
    return {s, T(0.0), T(0.0)};
  }
  if (xv > last) {
    const T s = (x - last) * inv_h;
    return {s + 1.0, s * 2.0 + 1.0, s * 3.0 + 1.0};
  }
  const T u = (x - lo) * inv_h;
  const T u2 = u * u;
  return {u, u2, u2 * u};
}

}  // namespace internal

template <typename T>
T BicubicSpline::operator()(const T& x, const T& y) const {
  assert(!cells_.empty() && "BicubicSpline evaluated before Create()");
  const int i = internal::FindInterval(x_, Value(x));
  const int j = internal::FindInterval(y_, Value(y));
  const std::array<T, 3> bu = internal::LocalCubicBasis(x, x_[i], x_[i + 1], x_.front(), x_.back());
  const std::array<T, 3> bv = internal::LocalCubicBasis(y, y_[j], y_[j + 1], y_.front(), y_.back());
  const Eigen::Matrix4d& a = cells_[static_cast<size_t>(i) * (y_.size() - 1) + j];
  // p = sum_k U_k sum_l a(k, l) V_l with U_0 = V_0 = 1.
  std::array<T, 4> w;
  for (int k = 0; k < 4; ++k) {
    w[k] = bv[0] * a(k, 1) + bv[1] * a(k, 2) + bv[2] * a(k, 3) + a(k, 0);
  }
  return bu[0] * w[1] + bu[1] * w[2] + bu[2] * w[3] + w[0];
}

}  // namespace gtgen::core

#endif  // GTGEN_CORE_SPLINE_IMPL_H_
