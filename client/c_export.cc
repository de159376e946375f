#include "client/c_export.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_format.h"
#include "core/spline.h"
#include "core/units.h"

namespace gtgen::client {
namespace {

constexpr int kFunctions = 5;  // C_L*, h*, gamma*, dC_L/dh, dC_L/dgamma (gtgen_eval's out)
constexpr const char* kFunctionNames[kFunctions] = {"C_L* [1]", "h* [ft]", "gamma* [rad]",
                                                    "dC_L/dh [1/ft]", "dC_L/dgamma [1/rad]"};
constexpr int kValuesPerLine = 3;

std::string Double(double v) { return absl::StrFormat("%.17g", v); }

// `static const double NAME[n] = {...};` with 17 significant digits.
std::string ArrayLiteral(const std::vector<double>& v) {
  std::string out = "{";
  for (size_t i = 0; i < v.size(); ++i) {
    out += (i % kValuesPerLine == 0) ? "\n    " : " ";
    out += Double(v[i]) + (i + 1 < v.size() ? "," : "");
  }
  return out + "}";
}

std::string Array2(const char* name, const std::array<core::CubicSpline, kFunctions>& splines,
                   const std::vector<double>& (core::CubicSpline::*field)() const) {
  std::string out = absl::StrFormat("static const double %s[GTGEN_FUNCTIONS][GTGEN_KNOTS] = {", name);
  for (int f = 0; f < kFunctions; ++f) {
    out += absl::StrFormat("\n  /* %s */ %s%s", kFunctionNames[f],
                           ArrayLiteral((splines[f].*field)()), f + 1 < kFunctions ? "," : "");
  }
  return out + "};\n";
}

double MaxAbs(const std::vector<double>& v) {
  double m = 0.0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

std::string Describe(const TableFile& file, const std::string& job_id) {
  const core::GainTable& t = file.table;
  return absl::StrFormat(
      " * Aircraft: %s. Job: %s. Grid points: %d; spline variable %s (%s ends,\n"
      " * linear extrapolation, as core/spline.h).\n",
      file.aircraft.name(), job_id.empty() ? "- (local table)" : job_id, t.points().size(),
      t.axis().Describe(), t.spline_ends() == core::SplineEnds::kNotAKnot ? "not-a-knot" : "natural");
}

std::string Header(const TableFile& file, const std::string& job_id, double max_dh,
                   double max_dg, double cl_max) {
  const core::GainTable& t = file.table;
  std::string h = "/* gtgen_table.h: a gain table for on-board use, written by `gtgen export "
                  "--format c`.\n" + Describe(file, job_id);
  h += " * The guidance law (report eq. 2-32):\n"
       " *   C_L = C_L*(E) + dC_L/dh(E) (h - h*(E)) + dC_L/dgamma(E) (gamma - gamma*(E)).\n"
       " * C99; no allocation; libm's log() only; no mutable globals (thread-safe). */\n"
       "#ifndef GTGEN_TABLE_H_\n#define GTGEN_TABLE_H_\n\n";
  h += absl::StrFormat("#define GTGEN_KNOTS %d\n", t.points().size());
  h += "/* Energy of the dash point (the terminal state) [ft]. */\n";
  h += "#define GTGEN_DASH_ENERGY_FT " + Double(t.dash().energy_ft) + "\n";
  h += "/* The valid range: energy-to-go E_d - E [ft], and energy E [ft]. */\n";
  h += "#define GTGEN_MIN_ENERGY_TO_GO_FT " + Double(t.min_energy_to_go_ft()) + "\n";
  h += "#define GTGEN_MAX_ENERGY_TO_GO_FT " + Double(t.max_energy_to_go_ft()) + "\n";
  h += "#define GTGEN_MIN_ENERGY_FT (GTGEN_DASH_ENERGY_FT - GTGEN_MAX_ENERGY_TO_GO_FT)\n";
  h += "#define GTGEN_MAX_ENERGY_FT (GTGEN_DASH_ENERGY_FT - GTGEN_MIN_ENERGY_TO_GO_FT)\n";
  h += absl::StrFormat(
      "/* Gain limits of gtgen_guided_cl near the terminal state (report 2.8.2): %g x the\n"
      " * largest magnitude of each gain at the knots. */\n", kGainLimitFactor);
  h += "#define GTGEN_MAX_ABS_DCL_DH_PER_FT " + Double(max_dh) + "\n";
  h += "#define GTGEN_MAX_ABS_DCL_DGAMMA_PER_RAD " + Double(max_dg) + "\n";
  h += "/* The largest C_Lmax(M) of the aircraft [1]: the bound of gtgen_guided_cl. */\n";
  h += "#define GTGEN_CL_MAX " + Double(cl_max) + "\n\n";
  h += "/* Indices of gtgen_eval's out[]. */\n"
       "enum {\n  GTGEN_CL = 0,             /* C_L* [1] */\n"
       "  GTGEN_H_FT = 1,           /* h* [ft] */\n"
       "  GTGEN_GAMMA_RAD = 2,      /* gamma* [rad] */\n"
       "  GTGEN_DCL_DH_PER_FT = 3,  /* dC_L/dh [1/ft] */\n"
       "  GTGEN_DCL_DGAMMA_PER_RAD = 4, /* dC_L/dgamma [1/rad] */\n"
       "  GTGEN_FUNCTIONS = 5\n};\n\n"
       "/* Return codes of gtgen_eval. */\n"
       "enum {\n  GTGEN_IN_RANGE = 0,\n"
       "  GTGEN_BELOW_RANGE = 1,  /* energy below GTGEN_MIN_ENERGY_FT: values at that end */\n"
       "  GTGEN_ABOVE_RANGE = 2,  /* energy above GTGEN_MAX_ENERGY_FT: values at that end */\n"
       "  GTGEN_NOT_FINITE = 3    /* energy NaN: out[] NaN */\n};\n\n"
       "/* The five functions at energy `energy_ft` [ft]: out = {C_L*, h* [ft], gamma* [rad],\n"
       " * dC_L/dh [1/ft], dC_L/dgamma [1/rad]}. Returns GTGEN_IN_RANGE inside the table. */\n"
       "int gtgen_eval(double energy_ft, double out[5]);\n\n"
       "/* The commanded C_L at energy `energy_ft` [ft], altitude `h_ft` [ft], path angle\n"
       " * `gamma_rad` [rad]: the law above with the functions held at the nearest end of the\n"
       " * range, the gains clamped to the limits above and C_L to +-GTGEN_CL_MAX. */\n"
       "double gtgen_guided_cl(double energy_ft, double h_ft, double gamma_rad);\n\n"
       "#endif /* GTGEN_TABLE_H_ */\n";
  return h;
}

constexpr const char* kEvaluation = R"C(
/* Index i of the interval [gtgen_knots[i], gtgen_knots[i+1]] holding s (the
 * last knot <= s), clamped to 0 .. GTGEN_KNOTS - 2. */
static int gtgen_interval(double s) {
  int lo = 0, hi = GTGEN_KNOTS;
  while (lo < hi) {
    const int mid = lo + (hi - lo) / 2;
    if (gtgen_knots[mid] <= s) {
      lo = mid + 1;
    } else {
      hi = mid;
    }
  }
  if (lo - 1 < 0) return 0;
  if (lo - 1 > GTGEN_KNOTS - 2) return GTGEN_KNOTS - 2;
  return lo - 1;
}

/* Function f at coordinate s: the interval's cubic, linear outside the knots. */
static double gtgen_spline(int f, double s) {
  const int last = GTGEN_KNOTS - 1;
  int i;
  double h, c2, c3, t;
  if (s < gtgen_knots[0]) return (s - gtgen_knots[0]) * gtgen_slopes[f][0] + gtgen_values[f][0];
  if (s > gtgen_knots[last]) {
    return (s - gtgen_knots[last]) * gtgen_slopes[f][last] + gtgen_values[f][last];
  }
  i = gtgen_interval(s);
  h = gtgen_knots[i + 1] - gtgen_knots[i];
  c2 = 0.5 * gtgen_second[f][i];
  c3 = (gtgen_second[f][i + 1] - gtgen_second[f][i]) / (6.0 * h);
  t = s - gtgen_knots[i];
  return ((t * c3 + c2) * t + gtgen_slopes[f][i]) * t + gtgen_values[f][i];
}

int gtgen_eval(double energy_ft, double out[5]) {
  double delta = GTGEN_DASH_ENERGY_FT - energy_ft;
  double s;
  int f, rc = GTGEN_IN_RANGE;
  if (energy_ft != energy_ft) {
    for (f = 0; f < GTGEN_FUNCTIONS; ++f) out[f] = energy_ft;
    return GTGEN_NOT_FINITE;
  }
  if (delta < GTGEN_MIN_ENERGY_TO_GO_FT) {
    delta = GTGEN_MIN_ENERGY_TO_GO_FT;
    rc = GTGEN_ABOVE_RANGE;
  } else if (delta > GTGEN_MAX_ENERGY_TO_GO_FT) {
    delta = GTGEN_MAX_ENERGY_TO_GO_FT;
    rc = GTGEN_BELOW_RANGE;
  }
  s = gtgen_coordinate(delta);
  for (f = 0; f < GTGEN_FUNCTIONS; ++f) out[f] = gtgen_spline(f, s);
  return rc;
}

static double gtgen_clamp(double v, double limit) {
  if (v > limit) return limit;
  if (v < -limit) return -limit;
  return v;
}

double gtgen_guided_cl(double energy_ft, double h_ft, double gamma_rad) {
  double v[GTGEN_FUNCTIONS];
  double k_h, k_gamma;
  gtgen_eval(energy_ft, v);
  k_h = gtgen_clamp(v[GTGEN_DCL_DH_PER_FT], GTGEN_MAX_ABS_DCL_DH_PER_FT);
  k_gamma = gtgen_clamp(v[GTGEN_DCL_DGAMMA_PER_RAD], GTGEN_MAX_ABS_DCL_DGAMMA_PER_RAD);
  return gtgen_clamp(v[GTGEN_CL] + k_h * (h_ft - v[GTGEN_H_FT]) + k_gamma * (gamma_rad - v[GTGEN_GAMMA_RAD]),
                     GTGEN_CL_MAX);
}
)C";

std::string Coordinate(const core::EnergyAxis& axis) {
  std::string c = "/* The splines' coordinate of energy-to-go delta [ft] (" + axis.Describe() +
                  "). */\nstatic double gtgen_coordinate(double delta) {\n";
  if (axis.kind == core::EnergyAxis::Kind::kLnEnergyToGo) return c + "  return log(delta);\n}\n";
  return c + "  return log(delta) + delta / " + Double(axis.delta_c_ft) + ";\n}\n";
}


// ---------------------------------------------------------------------------
// 3-D tables (core/gain_lattice.h): per heading column a natural spline in
// the coordinate; at a query the column values are splined in psi over the
// mirrored headings, by the same natural-spline solve as core/spline.cc.

constexpr int kLatticeOut = 10;  // u_v, u_h, h, gamma and the six quotient lift gains
constexpr const char* kLatticeNames[kLatticeOut] = {
    "u_v [1]", "u_h [1]", "h* [ft]", "gamma* [rad]", "du_v/dh [1/ft]", "du_v/dgamma [1/rad]",
    "du_v/dpsi [1/rad]", "du_h/dh [1/ft]", "du_h/dgamma [1/rad]", "du_h/dpsi [1/rad]"};
// Parity in psi of each (gain_lattice.cc): +1 even, -1 odd.
constexpr int kLatticeParity[kLatticeOut] = {+1, -1, +1, +1, +1, +1, -1, -1, -1, +1};

std::string IntArray(const std::vector<int>& v) {
  std::string out = "{";
  for (size_t i = 0; i < v.size(); ++i) out += absl::StrFormat("%s%d", i ? ", " : "", v[i]);
  return out + "}";
}

std::string LatticeHeader(const TableFile& file, const std::string& job_id, int columns,
                          int max_knots, double cl_max) {
  const core::GainTable& t = file.table;
  std::string h = "/* gtgen_table.h: a 3-D gain table (heading-to-go lattice) for on-board use,\n"
                  " * written by `gtgen export --format c`.\n" + Describe(file, job_id);
  h += " * The guidance law in the lift vector u = (u_v, u_h) = C_L (cos mu, sin mu):\n"
       " *   u = u*(E, psi) + du/dh (h - h*) + du/dgamma (gamma - gamma*),\n"
       " * psi the heading-to-go; psi < 0 by mirror symmetry (u_h odd, u_v even in psi).\n"
       " * C99; no allocation; libm's log() and exp() only; no mutable globals. */\n"
       "#ifndef GTGEN_TABLE_H_\n#define GTGEN_TABLE_H_\n\n#define GTGEN_LATTICE 1\n";
  h += absl::StrFormat("#define GTGEN_COLUMNS %d  /* heading-to-go columns */\n", columns);
  h += absl::StrFormat("#define GTGEN_MAX_KNOTS %d  /* knots of the psi = 0 column */\n",
                       max_knots);
  h += "#define GTGEN_DASH_ENERGY_FT " + Double(t.dash().energy_ft) + "\n";
  h += "/* The valid range of energy-to-go [ft] (the psi = 0 column); the heading-to-go\n"
       " * covered shrinks toward the dash point (gtgen_covered_heading_deg). */\n";
  h += "#define GTGEN_MIN_ENERGY_TO_GO_FT " + Double(t.min_energy_to_go_ft()) + "\n";
  h += "#define GTGEN_MAX_ENERGY_TO_GO_FT " + Double(t.max_energy_to_go_ft()) + "\n";
  h += "#define GTGEN_MIN_ENERGY_FT (GTGEN_DASH_ENERGY_FT - GTGEN_MAX_ENERGY_TO_GO_FT)\n";
  h += "#define GTGEN_MAX_ENERGY_FT (GTGEN_DASH_ENERGY_FT - GTGEN_MIN_ENERGY_TO_GO_FT)\n";
  h += "/* The bound on |u| of gtgen_guided_lift: the largest C_Lmax(M) of the aircraft. */\n";
  h += "#define GTGEN_CL_MAX " + Double(cl_max) + "\n\n";
  h += "/* Indices of gtgen_eval's out[]. */\nenum {\n";
  const char* names[kLatticeOut] = {"GTGEN_U_V", "GTGEN_U_H", "GTGEN_H_FT", "GTGEN_GAMMA_RAD",
                                    "GTGEN_DUV_DH_PER_FT", "GTGEN_DUV_DGAMMA_PER_RAD",
                                    "GTGEN_DUV_DPSI_PER_RAD", "GTGEN_DUH_DH_PER_FT",
                                    "GTGEN_DUH_DGAMMA_PER_RAD", "GTGEN_DUH_DPSI_PER_RAD"};
  for (int f = 0; f < kLatticeOut; ++f) {
    h += absl::StrFormat("  %s = %d,  /* %s */\n", names[f], f, kLatticeNames[f]);
  }
  h += absl::StrFormat("  GTGEN_FUNCTIONS = %d\n};\n\n", kLatticeOut);
  h += "/* Return codes of gtgen_eval. */\n"
       "enum {\n  GTGEN_IN_RANGE = 0,\n"
       "  GTGEN_BELOW_RANGE = 1,    /* energy below GTGEN_MIN_ENERGY_FT: the values at that end */\n"
       "  GTGEN_ABOVE_RANGE = 2,    /* energy above GTGEN_MAX_ENERGY_FT: the values at that end */\n"
       "  GTGEN_NOT_FINITE = 3,     /* energy or heading NaN: out[] NaN */\n"
       "  GTGEN_HEADING_RANGE = 4   /* |heading| beyond the covered one: the values there */\n"
       "};\n\n"
       "/* The largest |heading-to-go| [deg] the table answers at energy `energy_ft` [ft]. */\n"
       "double gtgen_covered_heading_deg(double energy_ft);\n\n"
       "/* The ten functions at energy `energy_ft` [ft] and heading-to-go `heading_to_go_deg`\n"
       " * [deg] (as `gtgen query`); GTGEN_IN_RANGE inside the table. */\n"
       "int gtgen_eval(double energy_ft, double heading_to_go_deg, double out[10]);\n\n"
       "/* The commanded lift vector u = (u_v, u_h) at energy [ft], heading-to-go [rad],\n"
       " * altitude [ft], path angle [rad]: the law above, the functions held at the nearest\n"
       " * covered point outside the lattice, |u| bounded by GTGEN_CL_MAX. */\n"
       "void gtgen_guided_lift(double energy_ft, double heading_to_go_rad, double h_ft,\n"
       "                       double gamma_rad, double u[2]);\n\n"
       "/* C_L = |u| of gtgen_guided_lift (the bank angle is atan2(u_h, u_v)). */\n"
       "double gtgen_guided_cl(double energy_ft, double heading_to_go_rad, double h_ft,\n"
       "                       double gamma_rad);\n\n"
       "#endif /* GTGEN_TABLE_H_ */\n";
  return h;
}

constexpr const char* kLatticeEvaluation = R"C(
static const int gtgen_parity[GTGEN_FUNCTIONS] = {1, -1, 1, 1, 1, 1, -1, -1, -1, 1};

/* Index i of the interval [x[i], x[i+1]] holding v (the last knot <= v), clamped. */
static int gtgen_interval(const double* x, int n, double v) {
  int lo = 0, hi = n;
  while (lo < hi) {
    const int mid = lo + (hi - lo) / 2;
    if (x[mid] <= v) {
      lo = mid + 1;
    } else {
      hi = mid;
    }
  }
  if (lo - 1 < 0) return 0;
  if (lo - 1 > n - 2) return n - 2;
  return lo - 1;
}

/* The cubic spline with knots x, values y, slopes d, second derivatives m at v. */
static double gtgen_cubic(const double* x, const double* y, const double* d, const double* m,
                          int n, double v) {
  int i;
  double h, c2, c3, t;
  if (v < x[0]) return (v - x[0]) * d[0] + y[0];
  if (v > x[n - 1]) return (v - x[n - 1]) * d[n - 1] + y[n - 1];
  i = gtgen_interval(x, n, v);
  h = x[i + 1] - x[i];
  c2 = 0.5 * m[i];
  c3 = (m[i + 1] - m[i]) / (6.0 * h);
  t = v - x[i];
  return ((t * c3 + c2) * t + d[i]) * t + y[i];
}

/* The natural spline through (x, y), n = 3 .. 2 GTGEN_COLUMNS - 1, at v. */
static double gtgen_natural(const double* x, const double* y, int n, double v) {
  double m[2 * GTGEN_COLUMNS] = {0.0}, d[2 * GTGEN_COLUMNS] = {0.0};
  double diag[2 * GTGEN_COLUMNS] = {0.0}, upper[2 * GTGEN_COLUMNS] = {0.0};
  double rhs[2 * GTGEN_COLUMNS] = {0.0};
  const int k = n - 2;
  int r, i;
  for (i = 0; i < n; ++i) m[i] = 0.0;
  for (r = 0; r < k; ++r) {
    const double h0 = x[r + 1] - x[r], h1 = x[r + 2] - x[r + 1];
    diag[r] = 2.0 * (h0 + h1);
    upper[r] = h1;
    rhs[r] = 6.0 * ((y[r + 2] - y[r + 1]) / h1 - (y[r + 1] - y[r]) / h0);
  }
  for (r = 1; r < k; ++r) {
    const double f = (x[r + 1] - x[r]) / diag[r - 1];
    diag[r] -= f * upper[r - 1];
    rhs[r] -= f * rhs[r - 1];
  }
  m[k] = rhs[k - 1] / diag[k - 1];
  for (r = k - 2; r >= 0; --r) m[r + 1] = (rhs[r] - upper[r] * m[r + 2]) / diag[r];
  for (i = 0; i + 1 < n; ++i) {
    const double h = x[i + 1] - x[i];
    d[i] = (y[i + 1] - y[i]) / h - h * (2.0 * m[i] + m[i + 1]) / 6.0;
  }
  {
    const double h = x[n - 1] - x[n - 2];
    d[n - 1] = (y[n - 1] - y[n - 2]) / h + h * (m[n - 2] + 2.0 * m[n - 1]) / 6.0;
  }
  return gtgen_cubic(x, y, d, m, n, v);
}

/* The last column covering energy-to-go e (-1: none). */
static int gtgen_covering(double e) {
  int j, last = -1;
  for (j = 0; j < GTGEN_COLUMNS; ++j) {
    if (!(e >= gtgen_min_etg[j] && e <= gtgen_max_etg[j])) break;
    ++last;
  }
  return last;
}

/* The functions at energy-to-go e, |psi| = a [deg], columns 0 .. last. */
static void gtgen_evaluate(double e, double a, int last, double out[GTGEN_FUNCTIONS]) {
  const double s = gtgen_coordinate(e);
  int f, j;
  for (f = 0; f < GTGEN_FUNCTIONS; ++f) {
    if (last == 0 || a == 0.0) {
      out[f] = gtgen_cubic(gtgen_knots[0], gtgen_values[0][f], gtgen_slopes[0][f],
                           gtgen_second[0][f], gtgen_knot_count[0], s);
    } else {
      double x[2 * GTGEN_COLUMNS] = {0.0}, y[2 * GTGEN_COLUMNS] = {0.0};
      double col[GTGEN_COLUMNS] = {0.0};
      int n = 0;
      for (j = 0; j <= last; ++j) {
        col[j] = gtgen_cubic(gtgen_knots[j], gtgen_values[j][f], gtgen_slopes[j][f],
                             gtgen_second[j][f], gtgen_knot_count[j], s);
      }
      for (j = last; j > 0; --j) {
        x[n] = -gtgen_headings_deg[j];
        y[n++] = gtgen_parity[f] * col[j];
      }
      for (j = 0; j <= last; ++j) {
        x[n] = gtgen_headings_deg[j];
        y[n++] = col[j];
      }
      out[f] = gtgen_natural(x, y, n, a);
    }
  }
}

static double gtgen_clampd(double v, double lo, double hi) {
  return v < lo ? lo : (v > hi ? hi : v);
}

double gtgen_covered_heading_deg(double energy_ft) {
  const int last = gtgen_covering(GTGEN_DASH_ENERGY_FT - energy_ft);
  return last < 0 ? 0.0 : gtgen_headings_deg[last];
}

int gtgen_eval(double energy_ft, double heading_to_go_deg, double out[10]) {
  double e = GTGEN_DASH_ENERGY_FT - energy_ft, a;
  int f, last, rc = GTGEN_IN_RANGE;
  if (energy_ft != energy_ft || heading_to_go_deg != heading_to_go_deg) {
    for (f = 0; f < GTGEN_FUNCTIONS; ++f) out[f] = energy_ft + heading_to_go_deg;
    return GTGEN_NOT_FINITE;
  }
  if (e < GTGEN_MIN_ENERGY_TO_GO_FT) rc = GTGEN_ABOVE_RANGE;
  if (e > GTGEN_MAX_ENERGY_TO_GO_FT) rc = GTGEN_BELOW_RANGE;
  e = gtgen_clampd(e, GTGEN_MIN_ENERGY_TO_GO_FT, GTGEN_MAX_ENERGY_TO_GO_FT);
  last = gtgen_covering(e);
  a = heading_to_go_deg < 0.0 ? -heading_to_go_deg : heading_to_go_deg;
  if (a > gtgen_headings_deg[last]) {
    a = gtgen_headings_deg[last];
    if (rc == GTGEN_IN_RANGE) rc = GTGEN_HEADING_RANGE;
  }
  gtgen_evaluate(e, a, last, out);
  if (heading_to_go_deg < 0.0) {
    for (f = 0; f < GTGEN_FUNCTIONS; ++f) out[f] *= gtgen_parity[f];
  }
  return rc;
}

void gtgen_guided_lift(double energy_ft, double heading_to_go_rad, double h_ft,
                       double gamma_rad, double u[2]) {
  double v[GTGEN_FUNCTIONS] = {0.0}, dh, dg, size2;
  const double psi_deg = heading_to_go_rad * GTGEN_DEG_PER_RAD;
  gtgen_eval(energy_ft, psi_deg, v);
  dh = h_ft - v[GTGEN_H_FT];
  dg = gamma_rad - v[GTGEN_GAMMA_RAD];
  u[0] = v[GTGEN_U_V] + v[GTGEN_DUV_DH_PER_FT] * dh + v[GTGEN_DUV_DGAMMA_PER_RAD] * dg;
  u[1] = v[GTGEN_U_H] + v[GTGEN_DUH_DH_PER_FT] * dh + v[GTGEN_DUH_DGAMMA_PER_RAD] * dg;
  size2 = u[0] * u[0] + u[1] * u[1];
  if (size2 > GTGEN_CL_MAX * GTGEN_CL_MAX) {
    const double scale = GTGEN_CL_MAX / exp(0.5 * log(size2));
    u[0] *= scale;
    u[1] *= scale;
  }
}

double gtgen_guided_cl(double energy_ft, double heading_to_go_rad, double h_ft,
                       double gamma_rad) {
  double u[2], size2;
  gtgen_guided_lift(energy_ft, heading_to_go_rad, h_ft, gamma_rad, u);
  size2 = u[0] * u[0] + u[1] * u[1];
  return size2 > 0.0 ? exp(0.5 * log(size2)) : 0.0;
}
)C";

absl::StatusOr<CExport> ExportLatticeC(const TableFile& file, const std::string& job_id) {
  const core::GainTable& t = file.table;
  const core::GainLattice& lattice = *t.lattice();
  const int columns = lattice.columns();
  const int max_knots = lattice.column_points(0);
  std::vector<int> counts;
  std::vector<double> min_etg, max_etg, headings;
  std::string knots = "static const double gtgen_knots[GTGEN_COLUMNS][GTGEN_MAX_KNOTS] = {";
  std::string arrays[3];
  const char* array_names[3] = {"gtgen_values", "gtgen_slopes", "gtgen_second"};
  for (int a = 0; a < 3; ++a) {
    arrays[a] = absl::StrFormat(
        "static const double %s[GTGEN_COLUMNS][GTGEN_FUNCTIONS][GTGEN_MAX_KNOTS] = {",
        array_names[a]);
  }
  for (int j = 0; j < columns; ++j) {
    // Column j as GainLattice::Create makes it: grid points 0 .. n_j - 1,
    // knots increasing (grid order reversed), natural ends.
    const int n = lattice.column_points(j);
    std::vector<double> s(max_knots, 0.0);
    std::array<std::vector<double>, kLatticeOut> y;
    for (int i = n - 1; i >= 0; --i) s[n - 1 - i] = t.axis().Coordinate(t.points()[i].energy_to_go_ft);
    for (int f = 0; f < kLatticeOut; ++f) y[f].assign(n, 0.0);
    for (const core::LatticePoint& p : lattice.points()) {
      if (p.heading_index != j || p.grid_index >= n) continue;
      for (int f = 0; f < kLatticeOut; ++f) y[f][n - 1 - p.grid_index] = p.values[f];
    }
    counts.push_back(n);
    headings.push_back(lattice.headings_deg()[j]);
    max_etg.push_back(t.points()[0].energy_to_go_ft);
    min_etg.push_back(t.points()[n - 1].energy_to_go_ft);
    knots += absl::StrFormat("\n  /* psi = %g deg */ %s%s", headings.back(), ArrayLiteral(s),
                             j + 1 < columns ? "," : "");
    for (int a = 0; a < 3; ++a) arrays[a] += absl::StrFormat("\n  /* psi = %g deg */ {", headings.back());
    for (int f = 0; f < kLatticeOut; ++f) {
      auto sp = core::CubicSpline::Create(std::vector<double>(s.begin(), s.begin() + n), y[f],
                                          kLatticeNames[f]);
      if (!sp.ok()) return sp.status();
      const std::vector<double>* fields[3] = {&sp->y(), &sp->first_derivatives(),
                                              &sp->second_derivatives()};
      for (int a = 0; a < 3; ++a) {
        std::vector<double> padded = *fields[a];
        padded.resize(max_knots, 0.0);
        arrays[a] += absl::StrFormat("\n    /* %s */ %s%s", kLatticeNames[f], ArrayLiteral(padded),
                                     f + 1 < kLatticeOut ? "," : "");
      }
    }
    for (int a = 0; a < 3; ++a) arrays[a] += j + 1 < columns ? "}," : "}";
  }
  const double cl_max = MaxAbs(file.aircraft.cl_max_spline().y());
  CExport out;
  out.header = LatticeHeader(file, job_id, columns, max_knots, cl_max);
  out.source = "/* gtgen_table.c: the 3-D gain table of gtgen_table.h (generated; do not edit).\n" +
               Describe(file, job_id) + " */\n#include \"gtgen_table.h\"\n\n#include <math.h>\n\n";
  out.source += "#define GTGEN_DEG_PER_RAD " + Double(core::kDegPerRad) + "\n\n";
  out.source += "/* Per column: its heading-to-go [deg], knot count, energy-to-go range [ft]. */\n";
  out.source += "static const double gtgen_headings_deg[GTGEN_COLUMNS] = " + ArrayLiteral(headings) + ";\n";
  out.source += "static const int gtgen_knot_count[GTGEN_COLUMNS] = " + IntArray(counts) + ";\n";
  out.source += "static const double gtgen_min_etg[GTGEN_COLUMNS] = " + ArrayLiteral(min_etg) + ";\n";
  out.source += "static const double gtgen_max_etg[GTGEN_COLUMNS] = " + ArrayLiteral(max_etg) + ";\n";
  out.source += "/* Knots (the coordinate below, increasing; unused slots 0) and per function the\n"
                " * values, first and second derivatives in the coordinate at the knots. */\n";
  out.source += knots + "};\n";
  for (int a = 0; a < 3; ++a) out.source += arrays[a] + "};\n";
  out.source += "\n" + Coordinate(t.axis()) + kLatticeEvaluation;
  return out;
}
}  // namespace

absl::StatusOr<CExport> ExportC(const TableFile& file, const std::string& job_id) {
  const core::GainTable& t = file.table;
  if (t.lattice() != nullptr) return ExportLatticeC(file, job_id);
  // The table's splines, made again from its points as GainTable::Create
  // makes them (knots increasing: grid order reversed), bit for bit.
  std::vector<double> s;
  std::array<std::vector<double>, kFunctions> y;
  for (auto it = t.points().rbegin(); it != t.points().rend(); ++it) {
    s.push_back(t.axis().Coordinate(it->energy_to_go_ft));
    const std::array<double, kFunctions> v = {it->cl, it->h_ft, it->gamma_rad, it->dcl_dh_per_ft,
                                              it->dcl_dgamma_per_rad};
    for (int f = 0; f < kFunctions; ++f) y[f].push_back(v[f]);
  }
  std::array<core::CubicSpline, kFunctions> splines;
  for (int f = 0; f < kFunctions; ++f) {
    auto sp = core::CubicSpline::Create(s, y[f], kFunctionNames[f], t.spline_ends());
    if (!sp.ok()) return sp.status();
    splines[f] = *std::move(sp);
  }
  const double max_dh = kGainLimitFactor * MaxAbs(y[3]);
  const double max_dg = kGainLimitFactor * MaxAbs(y[4]);
  const double cl_max = MaxAbs(file.aircraft.cl_max_spline().y());
  CExport out;
  out.header = Header(file, job_id, max_dh, max_dg, cl_max);
  out.source = "/* gtgen_table.c: the gain table of gtgen_table.h (generated; do not edit).\n" +
               Describe(file, job_id) + " */\n#include \"gtgen_table.h\"\n\n#include <math.h>\n\n";
  out.source += "/* Knots: the coordinate below at the grid points, increasing. */\n";
  out.source += "static const double gtgen_knots[GTGEN_KNOTS] = " + ArrayLiteral(s) + ";\n";
  out.source += "/* Per function (gtgen_eval's order): values, first and second derivatives in "
                "the coordinate at the knots. */\n";
  out.source += Array2("gtgen_values", splines, &core::CubicSpline::y);
  out.source += Array2("gtgen_slopes", splines, &core::CubicSpline::first_derivatives);
  out.source += Array2("gtgen_second", splines, &core::CubicSpline::second_derivatives);
  out.source += "\n" + Coordinate(t.axis()) + kEvaluation;
  return out;
}

}  // namespace gtgen::client
