// Pieces shared by the closed-loop checks (simulate.h, simulate_turning.h).
// Thread-safe: pure functions.
#ifndef GTGEN_CORE_CLOSED_LOOP_H_
#define GTGEN_CORE_CLOSED_LOOP_H_

#include <algorithm>
#include <array>
#include <vector>

namespace gtgen::core {

// A closed-loop run whose range deficit (optimal minus guided range, from the
// same start) exceeds this fraction of the optimal range is worth a warning
// (gtgen simulate, gtgen report: client/closed_loop_warning.h). 0.5 %: the
// default F-4 table (error-controlled grid, 60 points) stays well inside it
// from the starts of docs/numerical-results.md (measured: 0.00015 % from 0,
// +1 000 ft; 0.075 % from +15 000 ft; at most 0.086 %, 624 ft of 722 430 ft,
// from -10 000 ft; the 3-D table 1.4e-5 from a 30 deg heading error), while
// a coarse fixed grid does not (--grid 8: 4.35 % from zero offset): the
// threshold is 6 times the worst default-table run and a ninth of the coarse
// one. The seed-interceptor's default table, whose grid reached its point cap
// before meeting its tolerance, loses 0.70 % from +15 000 ft and is warned
// about. A start far off the nominal can exceed the threshold with a fine
// table too (the linear law's own limit): the warning says so.
inline constexpr double kLargeRangeDeficitFraction = 5e-3;

// h [ft] at time t of samples in time order (fields time_s, h_ft), linear
// between samples, held at the ends.
template <class Sample>
double AltitudeAt(const std::vector<Sample>& s, double t) {
  auto it = std::lower_bound(s.begin(), s.end(), t,
                             [](const Sample& a, double v) { return a.time_s < v; });
  if (it == s.begin()) return s.front().h_ft;
  if (it == s.end()) return s.back().h_ft;
  const Sample& b = *it;
  const Sample& a = *(it - 1);
  return a.h_ft + (b.h_ft - a.h_ft) * (t - a.time_s) / (b.time_s - a.time_s);
}

// The corrector matrix of a guided model's right-hand side by central
// differences with the given steps (column-major into j, N x N); accuracy
// comes from the integrator's error control, not from this matrix. Nonzero if
// the right-hand side fails at a displaced state.
template <int N, class Rhs>
int CentralDifferenceJacobian(const Rhs& rhs, const std::array<double, N>& steps, const double* y,
                              double* j) {
  double yp[N], ym[N], fp[N], fm[N];
  for (int c = 0; c < N; ++c) {
    std::copy(y, y + N, yp);
    std::copy(y, y + N, ym);
    yp[c] += steps[c];
    ym[c] -= steps[c];
    if (rhs(yp, fp) != 0 || rhs(ym, fm) != 0) return 1;
    for (int r = 0; r < N; ++r) j[c * N + r] = (fp[r] - fm[r]) / (2.0 * steps[c]);
  }
  return 0;
}

}  // namespace gtgen::core

#endif  // GTGEN_CORE_CLOSED_LOOP_H_
