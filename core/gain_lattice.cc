#include "core/gain_lattice.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <utility>

#include "absl/strings/str_format.h"
#include "core/units.h"

namespace gtgen::core {

namespace {

constexpr const char* kNames[kLatFunctionCount] = {
    "u_v",
    "u_h",
    "h_ft",
    "gamma_rad",
    "du_v_dh_per_ft",
    "du_v_dgamma_per_rad",
    "du_v_dpsi_per_rad",
    "du_h_dh_per_ft",
    "du_h_dgamma_per_rad",
    "du_h_dpsi_per_rad",
    "exact_du_v_dh_per_ft",
    "exact_du_v_dgamma_per_rad",
    "exact_du_v_dpsi_per_rad",
    "exact_du_h_dh_per_ft",
    "exact_du_h_dgamma_per_rad",
    "exact_du_h_dpsi_per_rad",
};

// +1: even in psi, -1: odd (the mirror image of a member flies psi -> -psi,
// chi -> -chi, u_h -> -u_h; h, gamma, u_v unchanged).
constexpr int kParity[kLatFunctionCount] = {+1, -1, +1, +1, +1, +1, -1, -1, -1, +1,
                                            +1, +1, -1, -1, -1, +1};

double JsonDigits(const nlohmann::json& j, const char* key) {
  if (!j.contains(key) || j.at(key).is_null()) return std::numeric_limits<double>::quiet_NaN();
  return j.at(key).get<double>();
}

nlohmann::json DigitsJson(double d) { return std::isnan(d) ? nlohmann::json() : nlohmann::json(d); }

}  // namespace

const char* LatticeFunctionName(int f) {
  return f >= 0 && f < kLatFunctionCount ? kNames[f] : "unknown";
}

PolarGains ToPolar(const std::array<double, kLatFunctionCount>& v, int first_gain) {
  PolarGains p;
  const double uv = v[kLatUv], uh = v[kLatUh];
  p.cl = std::hypot(uv, uh);
  p.mu_rad = std::atan2(uh, uv);
  if (p.cl == 0.0) return p;
  for (int k = 0; k < 3; ++k) {
    const double duv = v[first_gain + k], duh = v[first_gain + 3 + k];
    p.dcl[k] = (uv * duv + uh * duh) / p.cl;
    p.dmu[k] = (uv * duh - uh * duv) / (p.cl * p.cl);
  }
  return p;
}

nlohmann::json LatticePointToJson(const LatticePoint& p) {
  nlohmann::json j = {{"grid_index", p.grid_index},
                      {"heading_index", p.heading_index},
                      {"heading_to_go_deg", p.heading_to_go_deg},
                      {"energy_ft", p.energy_ft},
                      {"energy_to_go_ft", p.energy_to_go_ft},
                      {"time_s", p.time_s}};
  for (int f = 0; f < kLatFunctionCount; ++f) j[kNames[f]] = p.values[f];
  const PolarGains q = ToPolar(p.values, kLatDuvDh);
  const PolarGains e = ToPolar(p.values, kLatExactDuvDh);
  j["cl"] = q.cl;
  j["mu_rad"] = q.mu_rad;
  const char* wrt[3] = {"dh_per_ft", "dgamma_per_rad", "dpsi_per_rad"};
  const char* mu_wrt[3] = {"dh_rad_per_ft", "dgamma_rad_per_rad", "dpsi_rad_per_rad"};
  for (int k = 0; k < 3; ++k) {
    j[std::string("dcl_") + wrt[k]] = q.dcl[k];
    j[std::string("dmu_") + mu_wrt[k]] = q.dmu[k];
    j[std::string("exact_dcl_") + wrt[k]] = e.dcl[k];
    j[std::string("exact_dmu_") + mu_wrt[k]] = e.dmu[k];
  }
  j["agreement_digits_h"] = DigitsJson(p.agreement_digits_h);
  j["agreement_digits_gamma"] = DigitsJson(p.agreement_digits_gamma);
  j["agreement_digits_psi"] = DigitsJson(p.agreement_digits_psi);
  return j;
}

LatticePoint LatticePointFromJsonOrThrow(const nlohmann::json& j) {
  LatticePoint p;
  p.grid_index = j.at("grid_index").get<int>();
  p.heading_index = j.at("heading_index").get<int>();
  p.heading_to_go_deg = j.at("heading_to_go_deg").get<double>();
  p.energy_ft = j.at("energy_ft").get<double>();
  p.energy_to_go_ft = j.at("energy_to_go_ft").get<double>();
  p.time_s = j.at("time_s").get<double>();
  for (int f = 0; f < kLatFunctionCount; ++f) p.values[f] = j.at(kNames[f]).get<double>();
  p.agreement_digits_h = JsonDigits(j, "agreement_digits_h");
  p.agreement_digits_gamma = JsonDigits(j, "agreement_digits_gamma");
  p.agreement_digits_psi = JsonDigits(j, "agreement_digits_psi");
  return p;
}

absl::StatusOr<GainLattice> GainLattice::Create(std::vector<double> headings_deg,
                                                std::vector<double> grid_energy_to_go_ft,
                                                std::vector<LatticePoint> points,
                                                EnergyAxis axis) {
  const int nh = static_cast<int>(headings_deg.size());
  const int ng = static_cast<int>(grid_energy_to_go_ft.size());
  if (nh < 2 || headings_deg[0] != 0.0) {
    return absl::InvalidArgumentError(
        "gain lattice: heading_to_go_deg needs 0 and at least one more heading");
  }
  std::map<std::pair<int, int>, const LatticePoint*> at;
  for (const LatticePoint& p : points) {
    if (p.grid_index < 0 || p.grid_index >= ng || p.heading_index < 0 || p.heading_index >= nh) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "gain lattice: point (%d, %d) outside the %d x %d lattice", p.grid_index,
          p.heading_index, ng, nh));
    }
    if (!at.emplace(std::make_pair(p.grid_index, p.heading_index), &p).second) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "gain lattice: point (%d, %d) given twice", p.grid_index, p.heading_index));
    }
  }
  GainLattice l;
  l.axis_ = axis;
  for (int j = 0; j < nh; ++j) {
    Column c;
    c.heading_deg = headings_deg[j];
    std::vector<double> s;
    std::array<std::vector<double>, kLatFunctionCount> y;
    for (int i = 0; i < ng; ++i) {
      auto it = at.find({i, j});
      if (it == at.end()) break;
      // Previous columns must cover this energy too (columns are nested).
      if (j > 0 && i >= static_cast<int>(l.columns_[j - 1].energy_to_go_ft.size())) break;
      c.energy_to_go_ft.push_back(grid_energy_to_go_ft[i]);
      s.push_back(axis.Coordinate(grid_energy_to_go_ft[i]));
      for (int f = 0; f < kLatFunctionCount; ++f) y[f].push_back(it->second->values[f]);
    }
    if (static_cast<int>(s.size()) < kMinColumnPoints) break;
    // Knots increasing in the coordinate: reverse grid order.
    std::reverse(s.begin(), s.end());
    for (int f = 0; f < kLatFunctionCount; ++f) {
      std::reverse(y[f].begin(), y[f].end());
      auto sp = CubicSpline::Create(s, y[f], kNames[f]);
      if (!sp.ok()) return sp.status();
      c.splines[f] = *std::move(sp);
    }
    c.max_energy_to_go_ft = c.energy_to_go_ft.front();
    c.min_energy_to_go_ft = c.energy_to_go_ft.back();
    l.columns_.push_back(std::move(c));
  }
  if (l.columns_.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "gain lattice: the psi = 0 column has fewer than %d points", kMinColumnPoints));
  }
  l.headings_deg_ = std::move(headings_deg);
  l.grid_energy_to_go_ft_ = std::move(grid_energy_to_go_ft);
  l.points_ = std::move(points);
  return l;
}

int GainLattice::CoveringColumns(double e) const {
  int last = -1;
  for (const Column& c : columns_) {
    if (!(e >= c.min_energy_to_go_ft && e <= c.max_energy_to_go_ft)) break;
    ++last;
  }
  return last;
}

double GainLattice::CoveredHeadingDeg(double e) const {
  const int last = CoveringColumns(e);
  return last < 0 ? 0.0 : columns_[last].heading_deg;
}

LatticeQuery GainLattice::Evaluate(double e, double abs_psi_deg, int last) const {
  const double s = axis_.Coordinate(e);
  LatticeQuery q;
  if (last == 0 || abs_psi_deg == 0.0) {
    for (int f = 0; f < kLatFunctionCount; ++f) q.values[f] = columns_[0].splines[f](s);
  } else {
    // Mirrored knots -psi_J .. psi_J.
    std::vector<double> knots;
    for (int j = last; j > 0; --j) knots.push_back(-columns_[j].heading_deg);
    for (int j = 0; j <= last; ++j) knots.push_back(columns_[j].heading_deg);
    for (int f = 0; f < kLatFunctionCount; ++f) {
      std::vector<double> col(last + 1);
      for (int j = 0; j <= last; ++j) col[j] = columns_[j].splines[f](s);
      std::vector<double> y;
      for (int j = last; j > 0; --j) y.push_back(kParity[f] * col[j]);
      y.insert(y.end(), col.begin(), col.end());
      auto sp = CubicSpline::Create(knots, std::move(y), kNames[f]);
      // The knots are strictly increasing and the values finite column
      // splines: Create cannot fail here but for non-finite values.
      q.values[f] = sp.ok() ? (*sp)(abs_psi_deg) : std::numeric_limits<double>::quiet_NaN();
    }
  }
  q.quotients = ToPolar(q.values, kLatDuvDh);
  q.exact = ToPolar(q.values, kLatExactDuvDh);
  return q;
}

namespace {

// The answer at psi < 0 from the one at |psi|.
void Mirror(LatticeQuery* q) {
  for (int f = 0; f < kLatFunctionCount; ++f) q->values[f] *= kParity[f];
  q->quotients = ToPolar(q->values, kLatDuvDh);
  q->exact = ToPolar(q->values, kLatExactDuvDh);
}

}  // namespace

absl::StatusOr<LatticeQuery> GainLattice::Query(double e, double psi_deg) const {
  const Column& c0 = columns_[0];
  if (!std::isfinite(e) || e < c0.min_energy_to_go_ft || e > c0.max_energy_to_go_ft) {
    return absl::OutOfRangeError(absl::StrFormat(
        "energy_to_go_ft = %.6g outside the table's range [%.6g, %.6g] ft", e,
        c0.min_energy_to_go_ft, c0.max_energy_to_go_ft));
  }
  const int last = CoveringColumns(e);
  const double covered = columns_[last].heading_deg;
  if (!std::isfinite(psi_deg) || std::abs(psi_deg) > covered) {
    return absl::OutOfRangeError(absl::StrFormat(
        "heading_to_go_deg = %.6g outside the table's range [%.6g, %.6g] deg at energy-to-go "
        "%.6g ft (the lattice has headings up to %.6g deg; above %.6g deg it is clipped or not "
        "converged at this energy-to-go)",
        psi_deg, -covered, covered, e, headings_deg_.back(), covered));
  }
  LatticeQuery q = Evaluate(e, std::abs(psi_deg), last);
  if (psi_deg < 0.0) Mirror(&q);
  return q;
}

std::array<double, 2> GainLattice::GuidanceLift(double dash_energy_ft, double energy_ft,
                                                double h_ft, double gamma_rad,
                                                double psi_rad) const {
  const Column& c0 = columns_[0];
  const double e =
      std::clamp(dash_energy_ft - energy_ft, c0.min_energy_to_go_ft, c0.max_energy_to_go_ft);
  const int last = CoveringColumns(e);
  const double psi_deg = psi_rad * kDegPerRad;
  const double abs_psi = std::min(std::abs(psi_deg), columns_[last].heading_deg);
  LatticeQuery q = Evaluate(e, abs_psi, last);
  if (psi_deg < 0.0) Mirror(&q);
  const auto& v = q.values;
  const double dh = h_ft - v[kLatH], dg = gamma_rad - v[kLatGamma];
  return {v[kLatUv] + v[kLatDuvDh] * dh + v[kLatDuvDgamma] * dg,
          v[kLatUh] + v[kLatDuhDh] * dh + v[kLatDuhDgamma] * dg};
}

nlohmann::json GainLattice::SplinesToJson() const {
  nlohmann::json cols = nlohmann::json::array();
  for (const Column& c : columns_) {
    nlohmann::json jc = {{"heading_to_go_deg", c.heading_deg},
                         {"points", c.energy_to_go_ft.size()},
                         {"energy_to_go_ft", {c.min_energy_to_go_ft, c.max_energy_to_go_ft}},
                         {"knots", c.splines[0].x()}};
    for (int f = 0; f < kLatFunctionCount; ++f) {
      jc[kNames[f]] = {{"values", c.splines[f].y()},
                       {"second_derivatives", c.splines[f].second_derivatives()}};
    }
    cols.push_back(std::move(jc));
  }
  return {{"headings_deg", headings_deg_},
          {"kind", "per heading: natural cubic splines in the energy axis's variable; across "
                   "headings: natural cubic spline on the mirrored headings (parity per function)"},
          {"columns", cols}};
}

}  // namespace gtgen::core
