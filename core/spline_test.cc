#include "core/spline.h"

#include <Eigen/Dense>
#include <cmath>
#include <string>
#include <vector>

#include "core/autodiff.h"
#include "core/units.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace gtgen::core {
namespace {

using ::testing::HasSubstr;

// Values at the knots and reproduced polynomials: rounding only.
constexpr double kExactTolerance = 1e-12;
// One-sided limits at a knot are taken this far from it.
constexpr double kLimitOffset = 1e-8;
// Allowed jump of f, f', f'' across a knot (relative to the size of the data);
// also covers the O(kLimitOffset) change of the function between the limits.
constexpr double kContinuityTolerance = 1e-6;
// Step of the central difference quotients, relative to the knot spacing.
constexpr double kFdStep = 1e-4;
// AD derivatives against central differences: O(step^2) truncation plus
// rounding of the quotient; relative to the size of the derivative.
constexpr double kFdTolerance = 1e-6;
// The same at a knot, where f''' jumps: the central quotient of f' is O(h).
constexpr double kFdKnotTolerance = 1e-3;
// Second differences of values, (f(x+h) - 2 f(x) + f(x-h))/h^2: rounding
// error ~ 1e-16 |f| / h^2 dominates.
constexpr double kFdSecondDifferenceTolerance = 1e-3;
// AD derivatives against the spline's own Derivative(): rounding only.
constexpr double kAdTolerance = 1e-11;

double Sin(double x) { return std::sin(x); }

std::vector<double> Linspace(double a, double b, int n) {
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) v[i] = a + (b - a) * i / (n - 1);
  return v;
}

CubicSpline MakeSpline(const std::vector<double>& x, double (*f)(double)) {
  std::vector<double> y;
  for (double xi : x) y.push_back(f(xi));
  absl::StatusOr<CubicSpline> s = CubicSpline::Create(x, y, "test");
  EXPECT_TRUE(s.ok()) << s.status();
  return *s;
}

// Non-uniform knots with non-trivial data.
CubicSpline IrregularSpline() {
  const std::vector<double> x = {-1.0, -0.3, 0.0, 0.4, 1.5, 1.6, 3.0};
  const std::vector<double> y = {2.0, -1.0, 0.5, 0.7, -2.0, -1.5, 1.0};
  absl::StatusOr<CubicSpline> s = CubicSpline::Create(x, y, "irregular");
  EXPECT_TRUE(s.ok()) << s.status();
  return *s;
}

// AD seeds: the variable `index` of the 6-vector with value x.
Ad1 MakeAd1(double x, int index) { return Ad1(x, 6, index); }
Ad2 MakeAd2(double x, int index) {
  Ad1Vec6 d;
  for (int k = 0; k < 6; ++k) d(k) = Ad1(k == index ? 1.0 : 0.0, Vec6::Zero());
  return Ad2(MakeAd1(x, index), d);
}

TEST(CubicSpline, InterpolatesKnotsExactly) {
  const CubicSpline s = IrregularSpline();
  for (size_t i = 0; i < s.x().size(); ++i) {
    EXPECT_NEAR(s(s.x()[i]), s.y()[i], kExactTolerance) << "knot " << i;
    EXPECT_NEAR(s.Derivative(s.x()[i], 0), s.y()[i], kExactTolerance) << "knot " << i;
  }
}

TEST(CubicSpline, SecondDerivativesSolveTheNaturalSplineSystem) {
  // Independent dense solve of the natural-spline equations.
  const CubicSpline s = IrregularSpline();
  const std::vector<double>& x = s.x();
  const std::vector<double>& y = s.y();
  const int n = static_cast<int>(x.size());
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  a(0, 0) = a(n - 1, n - 1) = 1.0;
  for (int i = 1; i + 1 < n; ++i) {
    const double h0 = x[i] - x[i - 1], h1 = x[i + 1] - x[i];
    a(i, i - 1) = h0;
    a(i, i) = 2.0 * (h0 + h1);
    a(i, i + 1) = h1;
    b(i) = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
  }
  const Eigen::VectorXd m = a.fullPivLu().solve(b);
  ASSERT_EQ(s.second_derivatives().size(), static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR(s.second_derivatives()[i], m(i), kExactTolerance * (1.0 + std::abs(m(i))));
  }
  EXPECT_EQ(s.second_derivatives().front(), 0.0);
  EXPECT_EQ(s.second_derivatives().back(), 0.0);
}

TEST(CubicSpline, ReproducesSineToFourthOrderAccuracy) {
  // sin has zero curvature at 0 and pi, so the natural end conditions are
  // exact and the classical bound |f - s| <= 5/384 h^4 max|f''''| applies.
  const int n = 21;
  const double h = kPi / (n - 1);
  const CubicSpline s = MakeSpline(Linspace(0.0, kPi, n), Sin);
  const double bound = 5.0 / 384.0 * std::pow(h, 4);
  double max_error = 0.0;
  for (double x : Linspace(0.0, kPi, 1001)) {
    max_error = std::max(max_error, std::abs(s(x) - std::sin(x)));
  }
  EXPECT_LT(max_error, bound);
  EXPECT_GT(max_error, 0.01 * bound);  // the test is sensitive at all
  // The derivatives converge too, one order less each.
  for (double x : Linspace(0.1, kPi - 0.1, 37)) {
    EXPECT_NEAR(s.Derivative(x, 1), std::cos(x), 10.0 * std::pow(h, 3));
    EXPECT_NEAR(s.Derivative(x, 2), -std::sin(x), 10.0 * h * h);
  }
}

TEST(CubicSpline, ReproducesStraightLineEverywhere) {
  const std::vector<double> x = {0.0, 1.0, 3.0, 3.5};
  const std::vector<double> y = {1.0, 3.0, 7.0, 8.0};  // y = 1 + 2 x
  absl::StatusOr<CubicSpline> s = CubicSpline::Create(x, y);
  ASSERT_TRUE(s.ok()) << s.status();
  for (double xi : Linspace(-5.0, 10.0, 61)) {
    EXPECT_NEAR((*s)(xi), 1.0 + 2.0 * xi, kExactTolerance * 100.0) << xi;
    EXPECT_NEAR(s->Derivative(xi, 1), 2.0, kExactTolerance * 100.0) << xi;
  }
}

TEST(CubicSpline, ValueAndTwoDerivativesAreContinuousAtKnots) {
  const CubicSpline s = IrregularSpline();
  for (size_t i = 0; i < s.x().size(); ++i) {
    const double xk = s.x()[i];
    for (int order = 0; order <= 2; ++order) {
      const double left = s.Derivative(xk - kLimitOffset, order);
      const double right = s.Derivative(xk + kLimitOffset, order);
      const double at = s.Derivative(xk, order);
      const double scale = 1.0 + std::abs(at);
      EXPECT_NEAR(left, right, kContinuityTolerance * scale) << "knot " << i << " order " << order;
      EXPECT_NEAR(left, at, kContinuityTolerance * scale) << "knot " << i << " order " << order;
    }
  }
}

TEST(CubicSpline, ExtrapolatesLinearlyWithEndSlopeAndIsC2AtTheEnds) {
  const CubicSpline s = IrregularSpline();
  const double x0 = s.x().front(), xn = s.x().back();
  const double slope0 = s.Derivative(x0, 1), slopen = s.Derivative(xn, 1);
  for (double d : {0.1, 1.0, 10.0}) {
    EXPECT_NEAR(s(x0 - d), s.y().front() - d * slope0, kExactTolerance * 100.0);
    EXPECT_NEAR(s(xn + d), s.y().back() + d * slopen, kExactTolerance * 100.0);
    EXPECT_EQ(s.Derivative(x0 - d, 1), slope0);
    EXPECT_EQ(s.Derivative(xn + d, 2), 0.0);
    EXPECT_EQ(s.Derivative(xn + d, 3), 0.0);
  }
  // Across the boundary: value, slope and curvature (zero: natural end).
  for (double xb : {x0, xn}) {
    for (int order = 0; order <= 2; ++order) {
      const double left = s.Derivative(xb - kLimitOffset, order);
      const double right = s.Derivative(xb + kLimitOffset, order);
      EXPECT_NEAR(left, right, kContinuityTolerance * (1.0 + std::abs(left)))
          << "x " << xb << " order " << order;
    }
    EXPECT_NEAR(s.Derivative(xb, 2), 0.0, kExactTolerance);
  }
}

TEST(CubicSpline, ThirdDerivativeIsPiecewiseConstant) {
  const CubicSpline s = IrregularSpline();
  const double a = s.x()[1], b = s.x()[2];
  EXPECT_NEAR(s.Derivative(a + 0.1 * (b - a), 3), s.Derivative(a + 0.9 * (b - a), 3),
              kExactTolerance);
  EXPECT_NEAR(s.Derivative(a + 0.5 * (b - a), 3) * (b - a), s.Derivative(b, 2) - s.Derivative(a, 2),
              1e-10);
}

TEST(CubicSpline, Ad1AndAd2DerivativesMatchCentralDifferences) {
  const CubicSpline s = IrregularSpline();
  const double h = kFdStep * 0.1;  // the smallest interval is 0.1 wide
  // Inside intervals, at interior and end knots, and in both extrapolation
  // regions. At a knot f''' jumps, so the central quotient of f' is only O(h)
  // accurate there: kFdKnotTolerance.
  struct Point {
    double x;
    bool at_knot;
  };
  for (const Point& p : std::vector<Point>{{-3.0, false},
                                           {-0.8, false},
                                           {-0.15, false},
                                           {0.0, true},
                                           {0.2, false},
                                           {1.55, false},
                                           {2.2, false},
                                           {3.0, true},
                                           {4.5, false}}) {
    const double x = p.x;
    const double tol2 = p.at_knot ? kFdKnotTolerance : kFdTolerance;
    const double fd1 = (s(x + h) - s(x - h)) / (2.0 * h);
    const double fd2 = (s.Derivative(x + h, 1) - s.Derivative(x - h, 1)) / (2.0 * h);
    const double fd2_values = (s(x + h) - 2.0 * s(x) + s(x - h)) / (h * h);

    const Ad1 y1 = s(MakeAd1(x, 2));
    EXPECT_NEAR(y1.value(), s(x), kExactTolerance) << x;
    EXPECT_NEAR(y1.derivatives()(2), fd1, kFdTolerance * (1.0 + std::abs(fd1))) << x;
    EXPECT_NEAR(y1.derivatives()(2), s.Derivative(x, 1), kAdTolerance) << x;
    EXPECT_EQ(y1.derivatives()(0), 0.0);

    const Ad2 y2 = s(MakeAd2(x, 4));
    EXPECT_NEAR(y2.value().value(), s(x), kExactTolerance) << x;
    EXPECT_NEAR(y2.value().derivatives()(4), fd1, kFdTolerance * (1.0 + std::abs(fd1))) << x;
    EXPECT_NEAR(y2.derivatives()(4).value(), fd1, kFdTolerance * (1.0 + std::abs(fd1))) << x;
    const double d2 = y2.derivatives()(4).derivatives()(4);
    EXPECT_NEAR(d2, fd2, tol2 * (1.0 + std::abs(fd2))) << x;
    EXPECT_NEAR(d2, fd2_values, kFdSecondDifferenceTolerance * (1.0 + std::abs(fd2))) << x;
    EXPECT_NEAR(d2, s.Derivative(x, 2), kAdTolerance * 10.0) << x;
    EXPECT_EQ(y2.derivatives()(1).derivatives()(4), 0.0);
  }
}

TEST(CubicSpline, ChainRuleThroughAd2) {
  // f(u) with u = x0 * x1: d2f/dx0 dx1 = f''(u) x0 x1 + f'(u).
  const CubicSpline s = IrregularSpline();
  const double a = 0.7, b = 1.3;
  const Ad2 u = MakeAd2(a, 0) * MakeAd2(b, 1);
  const Ad2 f = s(u);
  const double expected = s.Derivative(a * b, 2) * a * b + s.Derivative(a * b, 1);
  EXPECT_NEAR(f.derivatives()(0).derivatives()(1), expected, kAdTolerance * 10.0);
  EXPECT_NEAR(f.derivatives()(1).derivatives()(0), expected, kAdTolerance * 10.0);
}

TEST(CubicSpline, CreateRejectsBadInput) {
  struct Case {
    std::vector<double> x, y;
    std::string expected;
  };
  const double nan = std::nan("");
  const std::vector<Case> cases = {
      {{0, 1, 2}, {0, 1}, "3 x values but 2 y values"},
      {{0, 1}, {0, 1}, "at least 3"},
      {{0, 1, 1, 2}, {0, 1, 2, 3}, "x[2] = 1 is not greater than x[1] = 1"},
      {{0, 2, 1}, {0, 1, 2}, "x[2] = 1 is not greater than x[1] = 2"},
      {{0, nan, 2}, {0, 1, 2}, "x[1] = nan is not finite"},
      {{0, 1, 2}, {0, INFINITY, 2}, "y[1] = inf (at x = 1) is not finite"},
  };
  for (const Case& c : cases) {
    const absl::StatusOr<CubicSpline> s = CubicSpline::Create(c.x, c.y, "my_table");
    ASSERT_FALSE(s.ok()) << c.expected;
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(s.status().message()), HasSubstr("spline my_table"));
    EXPECT_THAT(std::string(s.status().message()), HasSubstr(c.expected));
  }
}

// ------------------------------------------------------------ bicubic ------

double Bilinear(double x, double y) { return 1.5 - 2.0 * x + 0.5 * y + 0.25 * x * y; }
double SmoothF(double x, double y) { return std::sin(x) * std::sin(y); }

BicubicSpline MakeLattice(const std::vector<double>& x, const std::vector<double>& y,
                          double (*f)(double, double)) {
  Eigen::MatrixXd z(x.size(), y.size());
  for (size_t i = 0; i < x.size(); ++i) {
    for (size_t j = 0; j < y.size(); ++j) z(i, j) = f(x[i], y[j]);
  }
  absl::StatusOr<BicubicSpline> s = BicubicSpline::Create(x, y, z, "test");
  EXPECT_TRUE(s.ok()) << s.status();
  return *s;
}

double IrregularData(double x, double y) { return std::cos(3.0 * x) + x * y * y - std::exp(-y); }
const std::vector<double> kLatticeX = {0.0, 0.2, 0.5, 0.6, 1.0, 1.8};
const std::vector<double> kLatticeY = {-1.0, 0.0, 2.0, 2.5, 4.0};

TEST(BicubicSpline, InterpolatesLatticeExactly) {
  const BicubicSpline s = MakeLattice(kLatticeX, kLatticeY, IrregularData);
  for (double x : kLatticeX) {
    for (double y : kLatticeY) {
      EXPECT_NEAR(s(x, y), IrregularData(x, y), kExactTolerance * 10.0) << x << ", " << y;
    }
  }
}

TEST(BicubicSpline, ReproducesBilinearFunctionExactlyInsideAndOutside) {
  const BicubicSpline s = MakeLattice(kLatticeX, kLatticeY, Bilinear);
  for (double x : Linspace(-1.0, 3.0, 23)) {
    for (double y : Linspace(-3.0, 6.0, 19)) {
      EXPECT_NEAR(s(x, y), Bilinear(x, y), kExactTolerance * 100.0) << x << ", " << y;
    }
  }
}

TEST(BicubicSpline, EqualsTensorProductOfOneDimensionalSplines) {
  // Evaluating 1-D splines along x for each lattice row y_j, then a spline in
  // y through those values, is the tensor-product spline, extrapolation
  // included. The bicubic Hermite cells must agree everywhere.
  const BicubicSpline s = MakeLattice(kLatticeX, kLatticeY, IrregularData);
  std::vector<CubicSpline> along_x;
  for (double y : kLatticeY) {
    std::vector<double> column;
    for (double x : kLatticeX) column.push_back(IrregularData(x, y));
    along_x.push_back(*CubicSpline::Create(kLatticeX, column));
  }
  for (double x : Linspace(-0.7, 2.6, 34)) {
    std::vector<double> g;
    for (const CubicSpline& c : along_x) g.push_back(c(x));
    const CubicSpline along_y = *CubicSpline::Create(kLatticeY, g);
    for (double y : Linspace(-2.5, 5.5, 29)) {
      const double expected = along_y(y);
      EXPECT_NEAR(s(x, y), expected, kExactTolerance * 100.0 * (1.0 + std::abs(expected)))
          << x << ", " << y;
    }
  }
}

TEST(BicubicSpline, ApproximatesSmoothFunction) {
  // sin x sin y on [0, pi]^2: zero curvature on the edges, so the natural
  // splines are exact there; each 1-D direction adds <= 5/384 h^4.
  const int n = 13;
  const double h = kPi / (n - 1);
  const BicubicSpline s = MakeLattice(Linspace(0.0, kPi, n), Linspace(0.0, kPi, n), SmoothF);
  const double bound = 2.0 * 5.0 / 384.0 * std::pow(h, 4);
  double max_error = 0.0;
  for (double x : Linspace(0.0, kPi, 97)) {
    for (double y : Linspace(0.0, kPi, 89)) {
      max_error = std::max(max_error, std::abs(s(x, y) - SmoothF(x, y)));
    }
  }
  EXPECT_LT(max_error, bound);
}

TEST(BicubicSpline, ExtrapolatesWithTensorProductOfLinearExtrapolation) {
  const BicubicSpline s = MakeLattice(kLatticeX, kLatticeY, IrregularData);
  const double x_max = kLatticeX.back(), y_min = kLatticeY.front();
  const double dx = 0.4, dy = -0.7;
  const double e = 1e-6;
  // Edge derivatives by central differences just inside the lattice are not
  // possible at the corner; use the tensor-product identity with AD instead.
  Ad2 xa = MakeAd2(x_max, 0), ya = MakeAd2(y_min, 1);
  const Ad2 corner = s(xa, ya);
  const double f = corner.value().value();
  const double fx = corner.derivatives()(0).value();
  const double fy = corner.derivatives()(1).value();
  const double fxy = corner.derivatives()(0).derivatives()(1);
  EXPECT_NEAR(s(x_max + dx, y_min + dy), f + dx * fx + dy * fy + dx * dy * fxy, 1e-12);
  // Beyond an edge with y inside: f(x_max, y) + dx f_x(x_max, y).
  const double y = 1.1;
  const double fx_edge = (s(x_max, y) - s(x_max - e, y)) / e;
  EXPECT_NEAR(s(x_max + dx, y), s(x_max, y) + dx * fx_edge, 1e-5);
}

TEST(BicubicSpline, IsC2AcrossCellBordersAndTheLatticeBoundary) {
  const BicubicSpline s = MakeLattice(kLatticeX, kLatticeY, IrregularData);
  // Second derivatives along x at x borders (fixed y) and along y at y
  // borders, from AD, including the outer boundary and the corners.
  auto d2 = [&](double x, double y) {
    const Ad2 v = s(MakeAd2(x, 0), MakeAd2(y, 1));
    return std::array<double, 6>{v.value().value(),
                                 v.derivatives()(0).value(),
                                 v.derivatives()(1).value(),
                                 v.derivatives()(0).derivatives()(0),
                                 v.derivatives()(1).derivatives()(1),
                                 v.derivatives()(0).derivatives()(1)};
  };
  for (double xb : kLatticeX) {
    for (double y : {-1.5, -1.0, 0.3, 2.5, 3.1, 4.0, 4.7}) {
      const auto left = d2(xb - kLimitOffset, y), right = d2(xb + kLimitOffset, y);
      for (int k = 0; k < 6; ++k) {
        EXPECT_NEAR(left[k], right[k], kContinuityTolerance * (1.0 + std::abs(left[k])))
            << "x border " << xb << " y " << y << " component " << k;
      }
    }
  }
  for (double yb : kLatticeY) {
    for (double x : {-0.5, 0.0, 0.3, 0.6, 1.7, 1.8, 2.4}) {
      const auto low = d2(x, yb - kLimitOffset), high = d2(x, yb + kLimitOffset);
      for (int k = 0; k < 6; ++k) {
        EXPECT_NEAR(low[k], high[k], kContinuityTolerance * (1.0 + std::abs(low[k])))
            << "y border " << yb << " x " << x << " component " << k;
      }
    }
  }
}

TEST(BicubicSpline, AdDerivativesMatchCentralDifferences) {
  const BicubicSpline s = MakeLattice(kLatticeX, kLatticeY, IrregularData);
  const double hx = kFdStep * 0.1, hy = kFdStep * 0.5;
  for (double x : {-0.4, 0.1, 0.55, 1.3, 2.5}) {
    for (double y : {-2.0, -0.5, 1.0, 3.0, 5.0}) {
      const double fx = (s(x + hx, y) - s(x - hx, y)) / (2.0 * hx);
      const double fy = (s(x, y + hy) - s(x, y - hy)) / (2.0 * hy);
      const double fxx = (s(x + hx, y) - 2.0 * s(x, y) + s(x - hx, y)) / (hx * hx);
      const double fyy = (s(x, y + hy) - 2.0 * s(x, y) + s(x, y - hy)) / (hy * hy);
      const double fxy =
          (s(x + hx, y + hy) - s(x + hx, y - hy) - s(x - hx, y + hy) + s(x - hx, y - hy)) /
          (4.0 * hx * hy);

      const Ad1 v1 = s(MakeAd1(x, 0), MakeAd1(y, 1));
      EXPECT_NEAR(v1.value(), s(x, y), kExactTolerance);
      EXPECT_NEAR(v1.derivatives()(0), fx, kFdTolerance * (1.0 + std::abs(fx))) << x << "," << y;
      EXPECT_NEAR(v1.derivatives()(1), fy, kFdTolerance * (1.0 + std::abs(fy))) << x << "," << y;

      const Ad2 v2 = s(MakeAd2(x, 0), MakeAd2(y, 1));
      const double tol2 = kFdSecondDifferenceTolerance;
      EXPECT_NEAR(v2.derivatives()(0).value(), fx, kFdTolerance * (1.0 + std::abs(fx)));
      EXPECT_NEAR(v2.derivatives()(0).derivatives()(0), fxx, tol2 * (1.0 + std::abs(fxx)))
          << x << "," << y;
      EXPECT_NEAR(v2.derivatives()(1).derivatives()(1), fyy, tol2 * (1.0 + std::abs(fyy)))
          << x << "," << y;
      EXPECT_NEAR(v2.derivatives()(0).derivatives()(1), fxy, tol2 * (1.0 + std::abs(fxy)))
          << x << "," << y;
      EXPECT_NEAR(v2.derivatives()(1).derivatives()(0), v2.derivatives()(0).derivatives()(1),
                  kAdTolerance);
    }
  }
}

TEST(BicubicSpline, CreateRejectsBadInput) {
  const std::vector<double> x = {0, 1, 2}, y = {0, 1, 2, 3};
  const Eigen::MatrixXd z = Eigen::MatrixXd::Ones(3, 4);
  auto message = [](const absl::StatusOr<BicubicSpline>& s) {
    EXPECT_FALSE(s.ok());
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
    return std::string(s.status().message());
  };
  EXPECT_THAT(message(BicubicSpline::Create(x, y, z.transpose(), "thrust")),
              HasSubstr("lattice thrust: z is 4 x 3, expected 3 x 4"));
  EXPECT_THAT(
      message(BicubicSpline::Create({0, 1}, {0, 1, 2, 3}, Eigen::MatrixXd::Ones(2, 4), "thrust")),
      HasSubstr("lattice thrust: x has 2 points"));
  EXPECT_THAT(message(BicubicSpline::Create(x, {0, 1, 3, 3}, z, "thrust")),
              HasSubstr("lattice thrust: y[3] = 3 is not greater than y[2] = 3"));
  Eigen::MatrixXd bad = z;
  bad(2, 1) = std::nan("");
  EXPECT_THAT(message(BicubicSpline::Create(x, y, bad, "thrust")),
              HasSubstr("lattice thrust: z(2, 1) = nan (at x = 2, y = 1) is not finite"));
}

}  // namespace
}  // namespace gtgen::core

namespace gtgen::core {
namespace {

// Not-a-knot ends (issue 15): any cubic is reproduced exactly on irregular
// knots (the natural condition cannot: its ends have f'' = 0), the third
// derivative is continuous at the second and last-but-one knots, and the
// interpolation error of a smooth function falls like h^4 up to the ends.
TEST(CubicSplineNotAKnot, ReproducesCubicsAndKeepsFourthOrderAtTheEnds) {
  const std::vector<double> x = {0.0, 0.3, 0.45, 1.1, 1.6, 2.0, 2.9};
  auto cubic = [](double t) { return 1.0 - 2.0 * t + 0.7 * t * t + 0.4 * t * t * t; };
  std::vector<double> y;
  for (double t : x) y.push_back(cubic(t));
  auto s = CubicSpline::Create(x, y, "cubic", SplineEnds::kNotAKnot);
  ASSERT_TRUE(s.ok()) << s.status();
  auto natural = CubicSpline::Create(x, y, "cubic");
  ASSERT_TRUE(natural.ok());
  double natural_err = 0.0;
  for (double t = 0.0; t <= 2.9; t += 0.01) {
    EXPECT_NEAR((*s)(t), cubic(t), 1e-12) << t;
    natural_err = std::max(natural_err, std::abs((*natural)(t) - cubic(t)));
  }
  EXPECT_GT(natural_err, 1e-3);
  EXPECT_NEAR(s->Derivative(0.2, 3), s->Derivative(0.35, 3), 1e-9);
  EXPECT_NEAR(s->Derivative(1.8, 3), s->Derivative(2.5, 3), 1e-9);
  // exp(t) on [0, 1]: halving h divides the largest error (ends included) by ~16.
  auto max_error = [](int intervals, SplineEnds ends) {
    std::vector<double> xs, ys;
    for (int i = 0; i <= intervals; ++i) {
      xs.push_back(static_cast<double>(i) / intervals);
      ys.push_back(std::exp(xs.back()));
    }
    auto sp = CubicSpline::Create(xs, ys, "exp", ends);
    double e = 0.0;
    for (double t = 0.0; t <= 1.0; t += 1e-4) e = std::max(e, std::abs((*sp)(t) - std::exp(t)));
    return e;
  };
  const double ratio = max_error(8, SplineEnds::kNotAKnot) / max_error(16, SplineEnds::kNotAKnot);
  EXPECT_GT(ratio, 12.0);
  EXPECT_LT(ratio, 20.0);
  const double natural_ratio = max_error(8, SplineEnds::kNatural) / max_error(16, SplineEnds::kNatural);
  EXPECT_LT(natural_ratio, 6.0);  // O(h^2) at the ends
}

}  // namespace
}  // namespace gtgen::core
