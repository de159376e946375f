// Cubic splines used for the aircraft data, the atmosphere and the gain tables.
//
// CubicSpline: natural cubic spline through (x_i, y_i), x strictly increasing,
// n >= 3 points. Outside [x_0, x_{n-1}] it extrapolates linearly with the end
// slope; since a natural spline has zero curvature at its ends this keeps the
// function C2 everywhere (the costate equations need C2 data, DESIGN.md §2).
// (With SplineEnds::kNotAKnot, for gain tables, the extrapolation is C1.)
//
// BicubicSpline: the tensor product of natural cubic splines on a rectangular
// lattice z(i, j) = f(x_i, y_j) ("spline lattice"), C2 in both arguments, with
// the tensor product of the same linear extrapolation outside the lattice.
//
// Evaluation is templated on the scalar so that automatic-differentiation
// types (core/autodiff.h) flow through; the interval is found from Value(x).
// Thread-safe after construction (const methods only).
#ifndef GTGEN_CORE_SPLINE_H_
#define GTGEN_CORE_SPLINE_H_

#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/autodiff.h"

namespace gtgen::core {

// End conditions of a CubicSpline. kNatural: zero second derivative at both
// ends (the default, and every spline before issue 15). kNotAKnot: the third
// derivative continuous at the second and the last-but-one knot (the first
// two and the last two intervals are one cubic each), which keeps the
// interpolation error O(h^4) up to the ends where the natural condition
// leaves O(h^2) wherever f'' != 0 at an end (the error-controlled gain
// tables, grid_refinement.h). Needs n >= 4 (with 3 points: natural).
enum class SplineEnds { kNatural = 0, kNotAKnot = 1 };

class CubicSpline {
 public:
  CubicSpline() = default;
  // Fits the cubic spline through (x_i, y_i) (any consistent units) with the
  // given end conditions (natural by default).
  // Fails with INVALID_ARGUMENT naming `name` if sizes differ, n < 3, any value
  // is not finite, or x is not strictly increasing (the message gives the index
  // and the two offending values).
  static absl::StatusOr<CubicSpline> Create(std::vector<double> x, std::vector<double> y,
                                            std::string_view name = "spline",
                                            SplineEnds ends = SplineEnds::kNatural);

  // The spline at x, in the units of y; x in the units of the knots. T is
  // double or an AD type of core/autodiff.h (Ad1, Ad2), whose derivatives are
  // exact (the cubic of the interval holding Value(x), or the extrapolation
  // line outside). Never fails; NaN propagates. Must not be called on an
  // empty (default-constructed) spline (asserts).
  template <typename T>
  T operator()(const T& x) const;
  // d^order f / dx^order at x, order 0..3 (plain doubles); at a knot the
  // interval to its right is used (only the third derivative jumps there);
  // outside the knots 0 for order >= 2. An order outside 0..3 asserts (0 in
  // release builds).
  double Derivative(double x, int order) const;

  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& y() const { return y_; }
  // Second derivatives at the knots (the spline's defining data).
  const std::vector<double>& second_derivatives() const { return m_; }
  // First derivatives at the knots (with y and the second derivatives, the
  // coefficients of every interval's cubic; the end ones are the slopes of
  // the linear extrapolation).
  const std::vector<double>& first_derivatives() const { return d_; }
  bool empty() const { return x_.empty(); }

 private:
  // Index i of the interval [x_i, x_{i+1}] used for `x` (clamped to 0..n-2).
  int Interval(double x) const;
  std::vector<double> x_, y_, m_;
  // First derivatives at the knots; with y_ and m_ they give the coefficients
  // of each interval's cubic and the end slopes used for extrapolation.
  std::vector<double> d_;
};

class BicubicSpline {
 public:
  BicubicSpline() = default;
  // z(i, j) = f(x_i, y_j); x and y strictly increasing with >= 3 points each;
  // all values finite. Errors are INVALID_ARGUMENT naming `name`, the axis and
  // the index.
  static absl::StatusOr<BicubicSpline> Create(std::vector<double> x, std::vector<double> y,
                                              Eigen::MatrixXd z, std::string_view name = "lattice");

  // f(x, y) in the units of z, for T = double, Ad1 or Ad2 (exact
  // derivatives, cross terms included). Never fails; NaN propagates. Must not
  // be called on an empty (default-constructed) lattice (asserts).
  template <typename T>
  T operator()(const T& x, const T& y) const;

  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& y() const { return y_; }

 private:
  std::vector<double> x_, y_;
  // Per cell (i, j), stored at i * (y_.size() - 1) + j: the coefficients a(k, l)
  // of the bicubic p(u, v) = sum a(k, l) u^k v^l in the local coordinates
  // u = (x - x_i)/(x_{i+1} - x_i), v likewise. Linear extrapolation needs no
  // more data: it evaluates the boundary cell's polynomial and its derivative
  // at the edge (see spline_impl.h).
  std::vector<Eigen::Matrix4d> cells_;
};

namespace internal {
// Index i of the interval [knots_i, knots_{i+1}] containing x, clamped to
// 0..n-2 (also for NaN). `knots` strictly increasing, n >= 2.
int FindInterval(const std::vector<double>& knots, double x);
}  // namespace internal

}  // namespace gtgen::core

#include "core/spline_impl.h"  // template definitions

#endif  // GTGEN_CORE_SPLINE_H_
