#include "core/spline.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace gtgen::core {
namespace {

// Checks that axis `v` has >= 3 finite, strictly increasing values. `prefix`
// names the spline ("spline cd0: "), `axis` the axis ("x").
absl::Status CheckAxis(const std::vector<double>& v, const std::string& prefix, const char* axis) {
  if (v.size() < 3) {
    return absl::InvalidArgumentError(
        absl::StrCat(prefix, axis, " has ", v.size(), " points; at least 3 are needed"));
  }
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat(prefix, axis, "[", i, "] = ", v[i], " is not finite"));
    }
    if (i > 0 && !(v[i] > v[i - 1])) {
      return absl::InvalidArgumentError(
          absl::StrCat(prefix, axis, "[", i, "] = ", v[i], " is not greater than ", axis, "[",
                       i - 1, "] = ", v[i - 1], " (", axis, " must increase)"));
    }
  }
  return absl::OkStatus();
}

// Second derivatives m of the natural cubic spline through (x, y): m_0 =
// m_{n-1} = 0 and, for 0 < i < n-1,
//   h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1}
//     = 6 ((y_{i+1} - y_i)/h_i - (y_i - y_{i-1})/h_{i-1}),
// solved by the Thomas algorithm (the system is diagonally dominant).
std::vector<double> NaturalSecondDerivatives(const std::vector<double>& x,
                                             const std::vector<double>& y) {
  const size_t n = x.size();
  std::vector<double> m(n, 0.0);
  if (n < 3) return m;
  const size_t k = n - 2;  // unknowns m_1 .. m_{n-2}
  std::vector<double> diag(k), upper(k), rhs(k);
  for (size_t r = 0; r < k; ++r) {
    const size_t i = r + 1;
    const double h0 = x[i] - x[i - 1];
    const double h1 = x[i + 1] - x[i];
    diag[r] = 2.0 * (h0 + h1);
    upper[r] = h1;
    rhs[r] = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
  }
  // Forward elimination; the sub-diagonal entry of row r is h_{r} = x_{r+1} - x_r.
  for (size_t r = 1; r < k; ++r) {
    const double lower = x[r + 1] - x[r];
    const double f = lower / diag[r - 1];
    diag[r] -= f * upper[r - 1];
    rhs[r] -= f * rhs[r - 1];
  }
  m[k] = rhs[k - 1] / diag[k - 1];
  for (size_t r = k - 1; r-- > 0;) {
    m[r + 1] = (rhs[r] - upper[r] * m[r + 2]) / diag[r];
  }
  return m;
}

// Second derivatives of the not-a-knot spline (n >= 4): the rows of
// NaturalSecondDerivatives for 0 < i < n-1, with m_0 and m_{n-1} eliminated by
// the continuity of the third derivative at x_1 and x_{n-2}:
//   m_0 = m_1 (1 + h_0/h_1) - m_2 h_0/h_1,
//   m_{n-1} = m_{n-2} (1 + h_{n-2}/h_{n-3}) - m_{n-3} h_{n-2}/h_{n-3};
// the tridiagonal system is solved by the Thomas algorithm.
std::vector<double> NotAKnotSecondDerivatives(const std::vector<double>& x,
                                              const std::vector<double>& y) {
  const size_t n = x.size();
  const size_t k = n - 2;  // unknowns m_1 .. m_{n-2}
  std::vector<double> lower(k, 0.0), diag(k), upper(k, 0.0), rhs(k);
  for (size_t r = 0; r < k; ++r) {
    const size_t i = r + 1;
    const double h0 = x[i] - x[i - 1];
    const double h1 = x[i + 1] - x[i];
    lower[r] = h0;
    diag[r] = 2.0 * (h0 + h1);
    upper[r] = h1;
    rhs[r] = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
  }
  {
    const double h0 = x[1] - x[0], h1 = x[2] - x[1];
    diag[0] += h0 * (1.0 + h0 / h1);
    upper[0] -= h0 * h0 / h1;
    lower[0] = 0.0;
  }
  {
    const double ha = x[n - 2] - x[n - 3], hb = x[n - 1] - x[n - 2];
    diag[k - 1] += hb * (1.0 + hb / ha);
    lower[k - 1] -= hb * hb / ha;
    upper[k - 1] = 0.0;
  }
  for (size_t r = 1; r < k; ++r) {
    const double f = lower[r] / diag[r - 1];
    diag[r] -= f * upper[r - 1];
    rhs[r] -= f * rhs[r - 1];
  }
  std::vector<double> m(n, 0.0);
  m[k] = rhs[k - 1] / diag[k - 1];
  for (size_t r = k - 1; r-- > 0;) m[r + 1] = (rhs[r] - upper[r] * m[r + 2]) / diag[r];
  const double h0 = x[1] - x[0], h1 = x[2] - x[1];
  m[0] = m[1] * (1.0 + h0 / h1) - m[2] * h0 / h1;
  const double ha = x[n - 2] - x[n - 3], hb = x[n - 1] - x[n - 2];
  m[n - 1] = m[n - 2] * (1.0 + hb / ha) - m[n - 3] * hb / ha;
  return m;
}

}  // namespace

namespace internal {

int FindInterval(const std::vector<double>& knots, double x) {
  assert(knots.size() >= 2);
  const int last = static_cast<int>(knots.size()) - 2;
  const int i =
      static_cast<int>(std::upper_bound(knots.begin(), knots.end(), x) - knots.begin()) - 1;
  return std::clamp(i, 0, last);
}

}  // namespace internal

absl::StatusOr<CubicSpline> CubicSpline::Create(std::vector<double> x, std::vector<double> y,
                                                std::string_view name, SplineEnds ends) {
  const std::string prefix = absl::StrCat("spline ", std::string(name), ": ");
  if (x.size() != y.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(prefix, x.size(), " x values but ", y.size(), " y values"));
  }
  if (absl::Status s = CheckAxis(x, prefix, "x"); !s.ok()) return s;
  for (size_t i = 0; i < y.size(); ++i) {
    if (!std::isfinite(y[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat(prefix, "y[", i, "] = ", y[i], " (at x = ", x[i], ") is not finite"));
    }
  }
  CubicSpline spline;
  spline.m_ = ends == SplineEnds::kNotAKnot && x.size() >= 4 ? NotAKnotSecondDerivatives(x, y)
                                                             : NaturalSecondDerivatives(x, y);
  const size_t n = x.size();
  spline.d_.resize(n);
  for (size_t i = 0; i + 1 < n; ++i) {
    const double h = x[i + 1] - x[i];
    spline.d_[i] = (y[i + 1] - y[i]) / h - h * (2.0 * spline.m_[i] + spline.m_[i + 1]) / 6.0;
  }
  const double h = x[n - 1] - x[n - 2];
  spline.d_[n - 1] =
      (y[n - 1] - y[n - 2]) / h + h * (spline.m_[n - 2] + 2.0 * spline.m_[n - 1]) / 6.0;
  spline.x_ = std::move(x);
  spline.y_ = std::move(y);
  return spline;
}

int CubicSpline::Interval(double x) const { return internal::FindInterval(x_, x); }

double CubicSpline::Derivative(double x, int order) const {
  assert(!empty() && "CubicSpline evaluated before Create()");
  assert(order >= 0 && order <= 3);
  const size_t last = x_.size() - 1;
  if (x < x_[0] || x > x_[last]) {
    const size_t e = x < x_[0] ? 0 : last;
    switch (order) {
      case 0:
        return y_[e] + (x - x_[e]) * d_[e];
      case 1:
        return d_[e];
      default:
        return 0.0;
    }
  }
  const int i = Interval(x);
  const double h = x_[i + 1] - x_[i];
  const double c2 = 0.5 * m_[i];
  const double c3 = (m_[i + 1] - m_[i]) / (6.0 * h);
  const double t = x - x_[i];
  switch (order) {
    case 0:
      return ((c3 * t + c2) * t + d_[i]) * t + y_[i];
    case 1:
      return (3.0 * c3 * t + 2.0 * c2) * t + d_[i];
    case 2:
      return 6.0 * c3 * t + 2.0 * c2;
    case 3:
      return 6.0 * c3;
    default:
      return 0.0;
  }
}

absl::StatusOr<BicubicSpline> BicubicSpline::Create(std::vector<double> x, std::vector<double> y,
                                                    Eigen::MatrixXd z, std::string_view name) {
  const std::string prefix = absl::StrCat("lattice ", std::string(name), ": ");
  if (absl::Status s = CheckAxis(x, prefix, "x"); !s.ok()) return s;
  if (absl::Status s = CheckAxis(y, prefix, "y"); !s.ok()) return s;
  const Eigen::Index nx = static_cast<Eigen::Index>(x.size());
  const Eigen::Index ny = static_cast<Eigen::Index>(y.size());
  if (z.rows() != nx || z.cols() != ny) {
    return absl::InvalidArgumentError(absl::StrCat(prefix, "z is ", z.rows(), " x ", z.cols(),
                                                   ", expected ", nx, " x ", ny,
                                                   " (x points by y points)"));
  }
  for (Eigen::Index i = 0; i < nx; ++i) {
    for (Eigen::Index j = 0; j < ny; ++j) {
      if (!std::isfinite(z(i, j))) {
        return absl::InvalidArgumentError(absl::StrCat(prefix, "z(", i, ", ", j, ") = ", z(i, j),
                                                       " (at x = ", x[i], ", y = ", y[j],
                                                       ") is not finite"));
      }
    }
  }

  // Corner derivatives of the tensor-product spline: f_x along x (one spline
  // per lattice column y_j), f_y along y (per row x_i), f_xy = d/dy of the
  // spline through f_x(x_i, .). The spline is bicubic on each cell, so these
  // 16 values per cell define it exactly (bicubic Hermite form).
  auto derivative_at_knots = [](const std::vector<double>& knots, std::vector<double> values) {
    const absl::StatusOr<CubicSpline> s = CubicSpline::Create(knots, std::move(values));
    assert(s.ok());  // the axis and the values were checked above
    std::vector<double> d(knots.size());
    for (size_t k = 0; k < knots.size(); ++k) d[k] = s->Derivative(knots[k], 1);
    return d;
  };
  Eigen::MatrixXd fx(nx, ny), fy(nx, ny), fxy(nx, ny);
  for (Eigen::Index j = 0; j < ny; ++j) {
    std::vector<double> column(nx);
    for (Eigen::Index i = 0; i < nx; ++i) column[i] = z(i, j);
    const std::vector<double> d = derivative_at_knots(x, std::move(column));
    for (Eigen::Index i = 0; i < nx; ++i) fx(i, j) = d[i];
  }
  for (Eigen::Index i = 0; i < nx; ++i) {
    std::vector<double> row(ny), row_fx(ny);
    for (Eigen::Index j = 0; j < ny; ++j) {
      row[j] = z(i, j);
      row_fx[j] = fx(i, j);
    }
    const std::vector<double> d = derivative_at_knots(y, std::move(row));
    const std::vector<double> dd = derivative_at_knots(y, std::move(row_fx));
    for (Eigen::Index j = 0; j < ny; ++j) {
      fy(i, j) = d[j];
      fxy(i, j) = dd[j];
    }
  }

  // Hermite basis: p(t) = sum_k a_k t^k with a = M (p0, p1, p0', p1').
  Eigen::Matrix4d hermite;
  // clang-format off
  hermite << 1, 0, 0, 0,
             0, 0, 1, 0,
            -3, 3, -2, -1,
             2, -2, 1, 1;
  // clang-format on
  BicubicSpline spline;
  spline.cells_.reserve(static_cast<size_t>((nx - 1) * (ny - 1)));
  for (Eigen::Index i = 0; i + 1 < nx; ++i) {
    const double hx = x[i + 1] - x[i];
    for (Eigen::Index j = 0; j + 1 < ny; ++j) {
      const double hy = y[j + 1] - y[j];
      // Rows: f at u = 0, 1, f_u at u = 0, 1; columns likewise in v.
      Eigen::Matrix4d f;
      for (int a = 0; a < 2; ++a) {
        for (int b = 0; b < 2; ++b) {
          const Eigen::Index ii = i + a, jj = j + b;
          f(a, b) = z(ii, jj);
          f(a, 2 + b) = fy(ii, jj) * hy;
          f(2 + a, b) = fx(ii, jj) * hx;
          f(2 + a, 2 + b) = fxy(ii, jj) * hx * hy;
        }
      }
      spline.cells_.push_back(hermite * f * hermite.transpose());
    }
  }
  spline.x_ = std::move(x);
  spline.y_ = std::move(y);
  return spline;
}

}  // namespace gtgen::core
