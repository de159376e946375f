#include "core/grid_refinement.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/mass_nominal.h"
#include "core/nominal.h"
#include "core/result_json.h"
#include "core/system.h"
#include "core/spline.h"

namespace gtgen::core {

namespace {

constexpr int kQuantities = 5;  // h, gamma, C_L, dC_L/dh, dC_L/dgamma
constexpr int kMaxEnergyNewtonIterations = 100;  // bisection steps included
constexpr double kEnergyNewtonTimeTol = 1e-12;  // relative to max(1, t)
constexpr double kEnergyNewtonEnergyTol = 1e-12;  // relative to E (1.3e-7 ft at 128 000 ft)

// Error of a gain value as a fraction of the gain's magnitude there: the
// largest |value| of the exact value and the two bracketing knots.
double GainFraction(double spline, double exact, double knot_a, double knot_b) {
  const double scale = std::max({std::abs(exact), std::abs(knot_a), std::abs(knot_b)});
  if (scale == 0.0) return 0.0;
  return std::abs(spline - exact) / scale;
}

double SampleValue(const GridSample& s, int q) {
  switch (q) {
    case 0: return s.h_ft;
    case 1: return s.gamma_rad;
    case 2: return s.cl;
    case 3: return s.dcl_dh_per_ft;
    default: return s.dcl_dgamma_per_rad;
  }
}

double* ErrorSlot(InterpolationError* e, int q) {
  switch (q) {
    case 0: return &e->h_ft;
    case 1: return &e->gamma_rad;
    case 2: return &e->cl;
    case 3: return &e->dcl_dh_fraction;
    default: return &e->dcl_dgamma_fraction;
  }
}

double ToleranceOf(const TableTolerance& t, int q) {
  switch (q) {
    case 0: return t.h_ft;
    case 1: return t.gamma_rad;
    case 2: return t.cl;
    default: return t.gain_fraction;
  }
}

// The five splines over knots increasing in the coordinate.
struct Splines {
  std::vector<double> x;
  std::vector<std::vector<double>> y = std::vector<std::vector<double>>(kQuantities);
  CubicSpline s[kQuantities];

  absl::Status Build(SplineEnds ends) {
    for (int q = 0; q < kQuantities; ++q) {
      auto sp = CubicSpline::Create(x, y[q], "energy grid", ends);
      if (!sp.ok()) return sp.status();
      s[q] = std::move(*sp);
    }
    return absl::OkStatus();
  }
  // Error of quantity q at `c` (units of the table, or a fraction for gains).
  double Error(const GridSample& c, int q) const {
    const double v = s[q](c.coordinate);
    const double exact = SampleValue(c, q);
    if (q < 3) return std::abs(v - exact);
    const int i = internal::FindInterval(x, c.coordinate);
    return GainFraction(v, exact, y[q][i], y[q][i + 1]);
  }
};

void AddError(const Splines& sp, const GridSample& c, InterpolationError* e) {
  for (int q = 0; q < kQuantities; ++q) {
    const double err = sp.Error(c, q);
    if (err > *ErrorSlot(e, q)) {
      *ErrorSlot(e, q) = err;
      e->at_energy_to_go_ft[q] = c.energy_to_go_ft;
    }
  }
}

nlohmann::json SampleToJson(const GridSample& s) {
  return {s.energy_to_go_ft, s.coordinate, s.time_s, s.h_ft, s.gamma_rad,
          s.cl, s.dcl_dh_per_ft, s.dcl_dgamma_per_rad};
}

GridSample SampleFromJsonOrThrow(const nlohmann::json& j) {
  const std::vector<double> v = j.get<std::vector<double>>();
  if (v.size() != 8) throw std::runtime_error("a check sample has 8 numbers");
  GridSample s;
  s.energy_to_go_ft = v[0];
  s.coordinate = v[1];
  s.time_s = v[2];
  s.h_ft = v[3];
  s.gamma_rad = v[4];
  s.cl = v[5];
  s.dcl_dh_per_ft = v[6];
  s.dcl_dgamma_per_rad = v[7];
  return s;
}

nlohmann::json ErrorToJson(const InterpolationError& e) {
  return {{"h_ft", e.h_ft},
          {"gamma_rad", e.gamma_rad},
          {"cl", e.cl},
          {"dcl_dh_fraction", e.dcl_dh_fraction},
          {"dcl_dgamma_fraction", e.dcl_dgamma_fraction},
          {"at_energy_to_go_ft",
           std::vector<double>(e.at_energy_to_go_ft, e.at_energy_to_go_ft + kQuantities)}};
}

InterpolationError ErrorFromJsonOrThrow(const nlohmann::json& j) {
  InterpolationError e;
  e.h_ft = j.value("h_ft", 0.0);
  e.gamma_rad = j.value("gamma_rad", 0.0);
  e.cl = j.value("cl", 0.0);
  e.dcl_dh_fraction = j.value("dcl_dh_fraction", 0.0);
  e.dcl_dgamma_fraction = j.value("dcl_dgamma_fraction", 0.0);
  const auto at = j.value("at_energy_to_go_ft", std::vector<double>());
  for (size_t q = 0; q < at.size() && q < kQuantities; ++q) e.at_energy_to_go_ft[q] = at[q];
  return e;
}

// The time where the nominal's energy is `energy_ft` and y there: linear
// guess inside the bracketing integration step, then Newton with
// E' = dE/dt of the system (the rule of the fixed grid, energy_grid.cc).
template <class System>
absl::StatusOr<std::pair<double, typename NominalGainsT<System>::Vec>> TimeAtEnergy(
    NominalGainsT<System>& gains,
    const std::vector<std::pair<double, typename NominalGainsT<System>::Vec>>& samples,
    size_t mono_end, double energy_ft) {
  size_t k = 0;
  {
    size_t lo = 0, hi = mono_end;  // samples[lo].E <= energy < samples[hi].E, if possible
    while (hi - lo > 1) {
      const size_t mid = (lo + hi) / 2;
      if (samples[mid].second[kEnergy] <= energy_ft) lo = mid; else hi = mid;
    }
    k = lo;
  }
  const auto& a = samples[k];
  const auto& b = samples[std::min(k + 1, mono_end)];
  double t = a.first;
  if (b.second[kEnergy] > a.second[kEnergy]) {
    t += (b.first - a.first) * (energy_ft - a.second[kEnergy]) /
         (b.second[kEnergy] - a.second[kEnergy]);
  }
  // Safeguarded Newton: E(t) rises through the bracket [lo, hi] of the
  // integration step; a step leaving it (E' small where the energy rate
  // nearly vanishes, near the end of the seed-interceptor's climb) is
  // replaced by bisection, and the bracket shrinks with the sign of E - E_k.
  // Converged in E (|E - E_k| <= kEnergyNewtonEnergyTol |E_k|) is tested at
  // the current iterate, before any step: where E' is small (0.05 ft/s near
  // the end of a climb) the integration's noise in E divided by E' exceeds any
  // time tolerance, and the energy is what the grid point needs. (Testing it
  // after the step returned the bisection midpoint of a bracket whose end was
  // the root: grid energies off by up to 11 ft, out of order near lift-off.)
  double lo = a.first, hi = b.first;
  for (int it = 0; it < kMaxEnergyNewtonIterations; ++it) {
    auto y = gains.StateAt(t);
    if (!y.ok()) return y.status();
    const double residual = energy_ft - (*y)[kEnergy];
    if (std::abs(residual) <= kEnergyNewtonEnergyTol * std::abs(energy_ft)) {
      return std::make_pair(t, *y);
    }
    if (residual > 0.0) lo = t; else hi = t;
    const double edot = gains.system().Rhs(*y)[kEnergy];
    double next = t + residual / edot;
    if (!(next > lo && next < hi) && hi > lo) next = 0.5 * (lo + hi);
    const double dt = next - t;
    t = next;
    if (std::abs(dt) < kEnergyNewtonTimeTol * std::max(1.0, t)) {  // converged in t
      auto yf = gains.StateAt(t);
      if (!yf.ok()) return yf.status();
      return std::make_pair(t, *yf);
    }
  }
  return absl::InternalError(absl::StrFormat(
      "energy grid: Newton on E(t) = %.9g ft did not converge in %d iterations (t = %.9g s)",
      energy_ft, kMaxEnergyNewtonIterations, t));
}

template <class System>
absl::StatusOr<GridSample> Evaluate(NominalGainsT<System>& gains, double t_s, double delta_ft,
                                    double coordinate) {
  auto p = gains.At(t_s);
  if (!p.ok()) return p.status();
  GridSample s;
  s.energy_to_go_ft = delta_ft;
  s.coordinate = coordinate;
  s.time_s = t_s;
  s.h_ft = p->y[kAltitude];
  s.gamma_rad = p->y[kPathAngle];
  s.cl = p->cl;
  s.dcl_dh_per_ft = p->dcl_dh_per_ft;
  s.dcl_dgamma_per_rad = p->dcl_dgamma_per_rad;
  return s;
}

}  // namespace

absl::Status ValidateTableTolerance(const TableTolerance& t) {
  const struct {
    const char* name;
    double v;
  } fields[] = {{"table_tolerance.h_ft", t.h_ft},
                {"table_tolerance.gamma_rad", t.gamma_rad},
                {"table_tolerance.cl", t.cl},
                {"table_tolerance.gain_fraction", t.gain_fraction}};
  for (const auto& f : fields) {
    if (!std::isfinite(f.v) || !(f.v > 0.0)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s = %g: must be finite and > 0", f.name, f.v));
    }
  }
  return absl::OkStatus();
}

nlohmann::json ToJson(const TableTolerance& t) {
  return {{"h_ft", t.h_ft}, {"gamma_rad", t.gamma_rad}, {"cl", t.cl},
          {"gain_fraction", t.gain_fraction}};
}

absl::StatusOr<TableTolerance> TableToleranceFromJson(const nlohmann::json& j) {
  try {
    TableTolerance t;
    t.h_ft = j.value("h_ft", t.h_ft);
    t.gamma_rad = j.value("gamma_rad", t.gamma_rad);
    t.cl = j.value("cl", t.cl);
    t.gain_fraction = j.value("gain_fraction", t.gain_fraction);
    return t;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("table_tolerance: %s", e.what()));
  }
}

absl::StatusOr<TableTolerance> ParseTableTolerance(const std::string& text) {
  TableTolerance t;
  for (absl::string_view item : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    std::vector<std::string> kv = absl::StrSplit(item, '=');
    double v = 0.0;
    if (kv.size() != 2 || !absl::SimpleAtod(kv[1], &v)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "--table-tolerance: '%s' is not NAME=VALUE (names h, gamma, cl, gain)", item));
    }
    if (kv[0] == "h") {
      t.h_ft = v;
    } else if (kv[0] == "gamma") {
      t.gamma_rad = v;
    } else if (kv[0] == "cl") {
      t.cl = v;
    } else if (kv[0] == "gain") {
      t.gain_fraction = v;
    } else {
      return absl::InvalidArgumentError(absl::StrFormat(
          "--table-tolerance: unknown quantity '%s' (h [ft], gamma [rad], cl, gain [fraction])",
          kv[0]));
    }
  }
  if (absl::Status st = ValidateTableTolerance(t); !st.ok()) return st;
  return t;
}

double InterpolationError::WorstRatio(const TableTolerance& t) const {
  InterpolationError copy = *this;
  double worst = 0.0;
  for (int q = 0; q < kQuantities; ++q) worst = std::max(worst, *ErrorSlot(&copy, q) / ToleranceOf(t, q));
  return worst;
}

nlohmann::json ToJson(const EnergyGridReport& r, bool with_checks) {
  nlohmann::json j = {{"rule", r.rule}, {"axis", r.axis.ToJson()}, {"points", r.points}};
  if (r.rule == "fixed") return j;
  j["spline_ends"] = SplineEndsName(r.spline_ends);
  j["tolerance"] = ToJson(r.tolerance);
  j["max_points"] = r.max_points;
  j["passes"] = r.passes;
  j["evaluations"] = r.evaluations;
  j["tolerance_met"] = r.tolerance_met;
  j["check_points"] = static_cast<int>(r.checks.size());
  j["interpolation_error"] = ErrorToJson(r.interpolation_error);
  j["message"] = r.message;
  if (with_checks) {
    nlohmann::json c = nlohmann::json::array();
    for (const GridSample& s : r.checks) c.push_back(SampleToJson(s));
    j["checks"] = c;
  }
  return j;
}

absl::StatusOr<EnergyGridReport> EnergyGridReportFromJson(const nlohmann::json& j) {
  try {
    EnergyGridReport r;
    r.rule = j.at("rule").get<std::string>();
    if (r.rule != "fixed" && r.rule != "tolerance") {
      return absl::InvalidArgumentError(
          absl::StrFormat("energy_grid: rule '%s' is not 'fixed' or 'tolerance'", r.rule));
    }
    auto axis = EnergyAxis::FromJson(j.at("axis"));
    if (!axis.ok()) return axis.status();
    r.axis = *axis;
    r.points = j.value("points", 0);
    if (r.rule == "fixed") return r;
    auto ends = SplineEndsFromName(j.value("spline_ends", std::string("natural")));
    if (!ends.ok()) return ends.status();
    r.spline_ends = *ends;
    auto tol = TableToleranceFromJson(j.value("tolerance", nlohmann::json::object()));
    if (!tol.ok()) return tol.status();
    r.tolerance = *tol;
    r.max_points = j.value("max_points", 0);
    r.passes = j.value("passes", 0);
    r.evaluations = j.value("evaluations", 0);
    r.tolerance_met = j.value("tolerance_met", false);
    r.interpolation_error =
        ErrorFromJsonOrThrow(j.value("interpolation_error", nlohmann::json::object()));
    r.message = j.value("message", std::string());
    if (j.contains("checks")) {
      for (const auto& c : j.at("checks")) r.checks.push_back(SampleFromJsonOrThrow(c));
    }
    return r;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("energy_grid: %s", e.what()));
  }
}

const char* SplineEndsName(SplineEnds ends) {
  return ends == SplineEnds::kNotAKnot ? "not_a_knot" : "natural";
}

absl::StatusOr<SplineEnds> SplineEndsFromName(const std::string& name) {
  if (name == "natural") return SplineEnds::kNatural;
  if (name == "not_a_knot") return SplineEnds::kNotAKnot;
  return absl::InvalidArgumentError(
      absl::StrFormat("energy_grid: spline_ends '%s' is not 'natural' or 'not_a_knot'", name));
}

absl::StatusOr<InterpolationError> MeasureInterpolationError(
    const EnergyAxis& axis, SplineEnds ends, const std::vector<GridPoint>& points,
    const std::vector<GridSample>& checks, bool exact_gains) {
  Splines sp;
  for (auto it = points.rbegin(); it != points.rend(); ++it) {
    sp.x.push_back(axis.Coordinate(it->energy_to_go_ft));
    sp.y[0].push_back(it->h_ft);
    sp.y[1].push_back(it->gamma_rad);
    sp.y[2].push_back(it->cl);
    sp.y[3].push_back(exact_gains ? it->exact_dcl_dh_per_ft : it->dcl_dh_per_ft);
    sp.y[4].push_back(exact_gains ? it->exact_dcl_dgamma_per_rad : it->dcl_dgamma_per_rad);
  }
  if (absl::Status st = sp.Build(ends); !st.ok()) return st;
  InterpolationError e;
  for (GridSample c : checks) {
    c.coordinate = axis.Coordinate(c.energy_to_go_ft);
    AddError(sp, c, &e);
  }
  return e;
}

absl::StatusOr<nlohmann::json> RecordForTable(const EnergyGridReport& report,
                                              const std::vector<GridPoint>& points) {
  EnergyGridReport r = report;
  r.points = static_cast<int>(points.size());
  if (r.rule == "tolerance") {
    auto e = MeasureInterpolationError(r.axis, r.spline_ends, points, r.checks);
    if (!e.ok()) return e.status();
    r.interpolation_error = *e;
    r.tolerance_met = e->WorstRatio(r.tolerance) <= 1.0;
  }
  nlohmann::json j = ToJson(r, /*with_checks=*/false);
  if (r.rule == "tolerance") {
    j["interpolation_error_note"] =
        "largest |spline - exact| at the check points (none a knot) of the final grid; the "
        "gains' splines are those of the central quotients, as a fraction of the gain";
  }
  return j;
}

template <class System>
absl::Status RefineEnergyGrid(
    NominalGainsT<System>& gains,
    const std::vector<std::pair<double, typename NominalGainsT<System>::Vec>>& samples,
    size_t mono_end, double dash_energy_ft, double delta_min_ft, double delta_max_ft,
    const TableTolerance& tolerance, int max_points,
    std::vector<GridKnot<System::kDim>>* knots, EnergyGridReport* report) {
  const EnergyAxis axis = EnergyAxis::LogLinear(kLogLinearScaleFraction * delta_max_ft);
  const double x_min = axis.Coordinate(delta_min_ft);
  const double x_max = axis.Coordinate(delta_max_ft);
  const double x_match = 1e-12 * (x_max - x_min);  // same coordinate (reuse an evaluation)
  max_points = std::max(max_points, kInitialIntervals + 1);
  std::map<double, GridSample> cache;
  // The exact values at coordinate x (x_min and x_max: the table's ends).
  auto eval = [&](double x) -> absl::StatusOr<GridSample> {
    auto it = cache.lower_bound(x - x_match);
    if (it != cache.end() && std::abs(it->first - x) <= x_match) return it->second;
    absl::StatusOr<GridSample> s;
    if (x == x_max) {
      s = Evaluate(gains, gains.solution().node_times_s.front(), delta_max_ft, x);
    } else {
      const double delta = x == x_min ? delta_min_ft : axis.EnergyToGo(x);
      auto ty = TimeAtEnergy(gains, samples, mono_end, dash_energy_ft - delta);
      if (!ty.ok()) return ty.status();
      s = Evaluate(gains, ty->first, delta, x);
    }
    if (!s.ok()) return s.status();
    cache.emplace(x, *s);
    return *s;
  };
  std::vector<double> xs;  // knots, increasing coordinate
  for (int i = 0; i <= kInitialIntervals; ++i) {
    xs.push_back(i == kInitialIntervals ? x_max
                                        : x_min + (x_max - x_min) * i / kInitialIntervals);
  }
  report->rule = "tolerance";
  report->axis = axis;
  report->spline_ends = SplineEnds::kNotAKnot;
  report->tolerance = tolerance;
  report->max_points = max_points;
  report->tolerance_met = false;
  bool capped = false;
  for (int pass = 1;; ++pass) {
    report->passes = pass;
    Splines sp;
    std::vector<GridSample> knot_samples;
    for (double x : xs) {
      auto s = eval(x);
      if (!s.ok()) return s.status();
      knot_samples.push_back(*s);
      sp.x.push_back(x);
      for (int q = 0; q < kQuantities; ++q) sp.y[q].push_back(SampleValue(*s, q));
    }
    if (absl::Status st = sp.Build(SplineEnds::kNotAKnot); !st.ok()) return st;
    // Judge every interval at its check points.
    std::vector<std::pair<double, int>> failing;  // (worst ratio, interval)
    std::vector<GridSample> checks;
    InterpolationError error;
    for (size_t i = 0; i + 1 < xs.size(); ++i) {
      double worst = 0.0;
      for (double f : kCheckFractions) {
        auto c = eval(xs[i] + f * (xs[i + 1] - xs[i]));
        if (!c.ok()) return c.status();
        checks.push_back(*c);
        AddError(sp, *c, &error);
        for (int q = 0; q < kQuantities; ++q) {
          worst = std::max(worst, sp.Error(*c, q) / ToleranceOf(tolerance, q));
        }
      }
      if (worst > 1.0) failing.emplace_back(worst, static_cast<int>(i));
    }
    report->checks = std::move(checks);
    report->interpolation_error = error;
    report->points = static_cast<int>(xs.size());
    if (failing.empty()) {
      report->tolerance_met = true;
      break;
    }
    if (capped || pass >= kMaxRefinementPasses) break;
    const int room = max_points - static_cast<int>(xs.size());
    if (room <= 0) break;
    if (static_cast<int>(failing.size()) > room) {
      std::sort(failing.begin(), failing.end(), std::greater<>());
      failing.resize(room);
      capped = true;  // judged once more, then stop
    }
    std::vector<double> added;
    for (const auto& [ratio, i] : failing) added.push_back(0.5 * (xs[i] + xs[i + 1]));
    xs.insert(xs.end(), added.begin(), added.end());
    std::sort(xs.begin(), xs.end());
  }
  report->evaluations = static_cast<int>(cache.size());
  report->message = absl::StrFormat(
      "%d knots after %d passes (%d exact evaluations); worst error / tolerance %.3g at the "
      "check points%s",
      report->points, report->passes, report->evaluations,
      report->interpolation_error.WorstRatio(tolerance),
      report->tolerance_met ? "" : (capped || static_cast<int>(xs.size()) >= max_points)
                                       ? ": tolerance not met within max_grid_points"
                                       : ": tolerance not met within the pass limit");
  // Knots in grid order: Delta decreasing, coordinate decreasing.
  knots->clear();
  for (auto it = xs.rbegin(); it != xs.rend(); ++it) {
    const GridSample& s = cache.lower_bound(*it - x_match)->second;
    auto y = gains.StateAt(s.time_s);
    if (!y.ok()) return y.status();
    knots->push_back({s.time_s, *y});
  }
  return absl::OkStatus();
}

template absl::Status RefineEnergyGrid<StateEulerSystem>(
    NominalGainsT<StateEulerSystem>&, const std::vector<std::pair<double, Vec6>>&, size_t,
    double, double, double, const TableTolerance&, int, std::vector<GridKnot<6>>*,
    EnergyGridReport*);
template absl::Status RefineEnergyGrid<VariableMassSystem>(
    NominalGainsT<VariableMassSystem>&, const std::vector<std::pair<double, Vec8>>&, size_t,
    double, double, double, const TableTolerance&, int, std::vector<GridKnot<8>>*,
    EnergyGridReport*);

template <class System>
absl::Status ChooseRefinedGrid(
    const System& sys, const ShootingSolutionT<System::kDim>& solution,
    const Eigen::Matrix<double, System::kStates, 1>& x0,
    const std::vector<typename ShootingSolverT<System>::Mat>& transitions,
    const typename ShootingSolverT<System>::Options& so,
    const std::vector<std::pair<double, typename ShootingSolverT<System>::Vec>>& samples,
    size_t mono_end, double dash_energy_ft, double delta_min_ft, double delta_max_ft,
    const TableTolerance& tolerance, int max_points, std::vector<GridPoint>* grid,
    std::vector<typename ShootingSolverT<System>::Vec>* grid_states, EnergyGridReport* report) {
  auto gains = NominalGainsT<System>::Create(sys, solution, x0, transitions, so);
  if (!gains.ok()) return gains.status();
  std::vector<GridKnot<System::kDim>> knots;
  if (absl::Status st = RefineEnergyGrid(**gains, samples, mono_end, dash_energy_ft, delta_min_ft,
                                         delta_max_ft, tolerance, max_points, &knots, report);
      !st.ok()) {
    return st;
  }
  grid->clear();
  grid_states->clear();
  for (size_t k = 0; k < knots.size(); ++k) {
    const auto& y = knots[k].y;
    GridPoint g;
    g.index = static_cast<int>(k);
    g.energy_ft = y[kEnergy];
    g.energy_to_go_ft = dash_energy_ft - y[kEnergy];
    g.time_s = knots[k].time_s;
    g.h_ft = y[kAltitude];
    g.gamma_rad = y[kPathAngle];
    g.cl = sys.Cl(y);
    grid->push_back(g);
    grid_states->push_back(y);
  }
  return absl::OkStatus();
}

template absl::Status ChooseRefinedGrid<StateEulerSystem>(
    const StateEulerSystem&, const ShootingSolution&, const Eigen::Vector3d&,
    const std::vector<Mat6>&, const ShootingOptions&, const std::vector<std::pair<double, Vec6>>&,
    size_t, double, double, double, const TableTolerance&, int, std::vector<GridPoint>*,
    std::vector<Vec6>*, EnergyGridReport*);
template absl::Status ChooseRefinedGrid<VariableMassSystem>(
    const VariableMassSystem&, const ShootingSolution8&, const Eigen::Vector4d&,
    const std::vector<Mat8>&, const ShootingOptions8&, const std::vector<std::pair<double, Vec8>>&,
    size_t, double, double, double, const TableTolerance&, int, std::vector<GridPoint>*,
    std::vector<Vec8>*, EnergyGridReport*);

namespace {

template <class System>
absl::StatusOr<InterpolationError> CheckTableT(const System& sys, const GainTable& table,
                                               const ShootingSolutionT<System::kDim>& solution,
                                               const Eigen::Matrix<double, System::kStates, 1>& x0,
                                               const typename ShootingSolverT<System>::Options& so,
                                               int count, std::vector<GridSample>* out_checks) {
  auto gains = NominalGainsT<System>::Create(sys, solution, x0, {}, so);
  if (!gains.ok()) return gains.status();
  std::vector<std::pair<double, typename NominalGainsT<System>::Vec>> samples;
  if (absl::Status st = (*gains)->Trajectory(&samples); !st.ok()) return st;
  size_t mono_end = samples.size() - 1;
  for (size_t k = 1; k < samples.size(); ++k) {
    if (!(samples[k].second[kEnergy] > samples[k - 1].second[kEnergy])) {
      mono_end = k - 1;
      break;
    }
  }
  const EnergyAxis& axis = table.axis();
  std::vector<double> knots;
  for (const GridPoint& p : table.points()) knots.push_back(axis.Coordinate(p.energy_to_go_ft));
  std::sort(knots.begin(), knots.end());
  const double x_min = knots.front(), x_max = knots.back();
  std::vector<GridSample> checks;
  for (int i = 0; i < count; ++i) {
    double x = x_min + (x_max - x_min) * (i + 0.5) / count;
    const int k = internal::FindInterval(knots, x);
    const double width = knots[k + 1] - knots[k];
    x = std::clamp(x, knots[k] + 1e-6 * width, knots[k + 1] - 1e-6 * width);
    const double delta = axis.EnergyToGo(x);
    auto ty = TimeAtEnergy(**gains, samples, mono_end, table.dash().energy_ft - delta);
    if (!ty.ok()) return ty.status();
    auto s = Evaluate(**gains, ty->first, delta, x);
    if (!s.ok()) return s.status();
    checks.push_back(*s);
  }
  auto e = MeasureInterpolationError(axis, table.spline_ends(), table.points(), checks);
  if (!e.ok()) return e.status();
  if (out_checks) *out_checks = std::move(checks);
  return *e;
}

}  // namespace

absl::StatusOr<InterpolationError> CheckTableAgainstNominal(const Aircraft& aircraft,
                                                            const GainTable& table, int count,
                                                            std::vector<GridSample>* checks) {
  if (count < 1) return absl::InvalidArgumentError("check table: count must be >= 1");
  const nlohmann::json& meta = table.metadata();
  try {
    // Tables written before `system`: their variable_mass flag.
    SystemKind kind = meta.value("variable_mass", false) ? SystemKind::kVariableMass
                                                         : SystemKind::kConstantWeight;
    if (meta.contains("system")) {
      auto stated = SystemKindFromName(meta.at("system").get<std::string>());
      if (!stated.ok()) return stated.status();
      kind = *stated;
    }
    const double e0 = meta.at("liftoff_energy_ft").get<double>();
    const double h0 = aircraft.limits().terrain_altitude_ft;
    const double w0 = meta.value("initial_weight_lbf", aircraft.weight_lbf());
    const double rtol = meta.at("options").value("integration_rtol", 1e-11);
    auto any = AnySolutionFromJson(meta.at("nominal").at("solution"), SystemDimension(kind));
    if (!any.ok()) return any.status();
    return VisitSystem(kind, aircraft, [&](const auto& sys) -> absl::StatusOr<InterpolationError> {
      using System = std::decay_t<decltype(sys)>;
      typename ShootingSolverT<System>::Options so;
      so.rtol = rtol;
      so.scale = JobSystem<System>::Scale(table.dash(), w0);
      return CheckTableT(sys, table, ToFixedSolution<System::kDim>(*any),
                         JobSystem<System>::Initial(e0, h0, w0), so, count, checks);
    });
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("check table: %s", e.what()));
  }
}

}  // namespace gtgen::core
