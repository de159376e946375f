#include "core/gain_table.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "absl/strings/str_format.h"

namespace gtgen::core {

namespace {

nlohmann::json DashToJson(const DashPoint& d) {
  return {{"energy_ft", d.energy_ft},     {"altitude_ft", d.altitude_ft},
          {"speed_ft_s", d.speed_ft_s},   {"mach", d.mach},
          {"cl", d.cl},                   {"lambda_e", d.lambda_e},
          {"lambda_h", d.lambda_h},       {"lambda_gamma", d.lambda_gamma},
          {"newton_iterations", d.newton_iterations}};
}

}  // namespace

nlohmann::json GridPointToJson(const GridPoint& p) {
  return {{"index", p.index},
          {"energy_ft", p.energy_ft},
          {"energy_to_go_ft", p.energy_to_go_ft},
          {"time_s", p.time_s},
          {"h_ft", p.h_ft},
          {"gamma_rad", p.gamma_rad},
          {"cl", p.cl},
          {"dcl_dh_per_ft", p.dcl_dh_per_ft},
          {"dcl_dgamma_per_rad", p.dcl_dgamma_per_rad},
          {"agreement_digits_h", p.agreement_digits_h},
          {"agreement_digits_gamma", p.agreement_digits_gamma},
          {"exact_dcl_dh_per_ft", p.exact_dcl_dh_per_ft},
          {"exact_dcl_dgamma_per_rad", p.exact_dcl_dgamma_per_rad}};
}

GridPoint GridPointFromJsonOrThrow(const nlohmann::json& g) {
  GridPoint p;
  p.index = g.at("index").get<int>();
  p.energy_ft = g.at("energy_ft").get<double>();
  p.energy_to_go_ft = g.at("energy_to_go_ft").get<double>();
  p.time_s = g.at("time_s").get<double>();
  p.h_ft = g.at("h_ft").get<double>();
  p.gamma_rad = g.at("gamma_rad").get<double>();
  p.cl = g.at("cl").get<double>();
  p.dcl_dh_per_ft = g.value("dcl_dh_per_ft", 0.0);
  p.dcl_dgamma_per_rad = g.value("dcl_dgamma_per_rad", 0.0);
  p.agreement_digits_h = g.value("agreement_digits_h", 0.0);
  p.agreement_digits_gamma = g.value("agreement_digits_gamma", 0.0);
  p.exact_dcl_dh_per_ft = g.value("exact_dcl_dh_per_ft", 0.0);
  p.exact_dcl_dgamma_per_rad = g.value("exact_dcl_dgamma_per_rad", 0.0);
  return p;
}

namespace {

nlohmann::json SplineToJson(const CubicSpline& s) {
  return {{"values", s.y()},
          {"second_derivatives", s.second_derivatives()},
          {"first_derivatives", s.first_derivatives()}};
}

}  // namespace

nlohmann::json DashPointToJson(const DashPoint& d) { return DashToJson(d); }

GridPoint SymmetricView(const LatticePoint& p) {
  GridPoint g;
  g.index = p.grid_index;
  g.energy_ft = p.energy_ft;
  g.energy_to_go_ft = p.energy_to_go_ft;
  g.time_s = p.time_s;
  g.h_ft = p.values[kLatH];
  g.gamma_rad = p.values[kLatGamma];
  const PolarGains q = ToPolar(p.values, kLatDuvDh);
  const PolarGains e = ToPolar(p.values, kLatExactDuvDh);
  g.cl = q.cl;
  g.dcl_dh_per_ft = q.dcl[0];
  g.dcl_dgamma_per_rad = q.dcl[1];
  g.exact_dcl_dh_per_ft = e.dcl[0];
  g.exact_dcl_dgamma_per_rad = e.dcl[1];
  g.agreement_digits_h = std::isnan(p.agreement_digits_h) ? 0.0 : p.agreement_digits_h;
  g.agreement_digits_gamma = std::isnan(p.agreement_digits_gamma) ? 0.0 : p.agreement_digits_gamma;
  return g;
}

absl::StatusOr<DashPoint> DashPointFromJson(const nlohmann::json& j) {
  try {
    DashPoint d;
    d.energy_ft = j.at("energy_ft").get<double>();
    d.altitude_ft = j.at("altitude_ft").get<double>();
    d.speed_ft_s = j.at("speed_ft_s").get<double>();
    d.mach = j.at("mach").get<double>();
    d.cl = j.at("cl").get<double>();
    d.lambda_e = j.at("lambda_e").get<double>();
    d.lambda_h = j.at("lambda_h").get<double>();
    d.lambda_gamma = j.at("lambda_gamma").get<double>();
    d.newton_iterations = j.value("newton_iterations", 0);
    return d;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("dash point: %s", e.what()));
  }
}

absl::StatusOr<GainTable> GainTable::Create(const DashPoint& dash, std::vector<GridPoint> points,
                                            nlohmann::json metadata) {
  if (points.size() < 3) {
    return absl::InvalidArgumentError(
        absl::StrFormat("gain table: %d grid points, at least 3 needed", points.size()));
  }
  for (size_t k = 0; k < points.size(); ++k) {
    if (!(points[k].energy_to_go_ft > 0.0)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "gain table: grid point %d: energy_to_go_ft = %.6g must be positive", k,
          points[k].energy_to_go_ft));
    }
    if (k > 0 && !(points[k].energy_to_go_ft < points[k - 1].energy_to_go_ft)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "gain table: grid point %d: energy_to_go_ft = %.6g is not below the previous %.6g", k,
          points[k].energy_to_go_ft, points[k - 1].energy_to_go_ft));
    }
  }
  GainTable t;
  t.dash_ = dash;
  t.points_ = std::move(points);
  t.metadata_ = std::move(metadata);
  // Issue 15: the splines' variable, recorded with the grid rule.
  if (t.metadata_.is_object() && t.metadata_.contains("energy_grid")) {
    auto axis = EnergyAxis::FromJson(t.metadata_.at("energy_grid").value("axis", nlohmann::json()));
    if (!axis.ok()) return axis.status();
    t.axis_ = *axis;
    const std::string ends = t.metadata_.at("energy_grid").value("spline_ends", "natural");
    if (ends == "not_a_knot") {
      t.ends_ = SplineEnds::kNotAKnot;
    } else if (ends != "natural") {
      return absl::InvalidArgumentError(absl::StrFormat(
          "gain table: energy_grid.spline_ends '%s' is not 'natural' or 'not_a_knot'", ends));
    }
  }
  // Knots increasing in the coordinate: reverse grid order.
  std::vector<double> s;
  std::vector<double> cl, h, g, kh, kg, eh, eg;
  for (auto it = t.points_.rbegin(); it != t.points_.rend(); ++it) {
    s.push_back(t.axis_.Coordinate(it->energy_to_go_ft));
    cl.push_back(it->cl);
    h.push_back(it->h_ft);
    g.push_back(it->gamma_rad);
    kh.push_back(it->dcl_dh_per_ft);
    kg.push_back(it->dcl_dgamma_per_rad);
    eh.push_back(it->exact_dcl_dh_per_ft);
    eg.push_back(it->exact_dcl_dgamma_per_rad);
  }
  auto make = [&](std::vector<double> y, const char* name, CubicSpline* out) -> absl::Status {
    auto sp = CubicSpline::Create(s, std::move(y), name, t.ends_);
    if (!sp.ok()) return sp.status();
    *out = std::move(*sp);
    return absl::OkStatus();
  };
  for (auto st : {make(cl, "cl", &t.cl_), make(h, "h_ft", &t.h_),
                  make(g, "gamma_rad", &t.gamma_), make(kh, "dcl_dh_per_ft", &t.dcl_dh_),
                  make(kg, "dcl_dgamma_per_rad", &t.dcl_dgamma_),
                  make(eh, "exact_dcl_dh_per_ft", &t.exact_dh_),
                  make(eg, "exact_dcl_dgamma_per_rad", &t.exact_dgamma_)}) {
    if (!st.ok()) return st;
  }
  return t;
}

absl::StatusOr<GainTable> GainTable::CreateWithLattice(const DashPoint& dash,
                                                       std::vector<GridPoint> points,
                                                       nlohmann::json metadata,
                                                       std::vector<LatticePoint> lattice_points) {
  auto table = Create(dash, std::move(points), std::move(metadata));
  if (!table.ok()) return table.status();
  std::vector<double> headings;
  try {
    headings = table->metadata_.at("lattice").at("headings_deg").get<std::vector<double>>();
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("gain table: lattice: %s", e.what()));
  }
  std::vector<double> energies;
  for (const GridPoint& g : table->points_) energies.push_back(g.energy_to_go_ft);
  auto lattice = GainLattice::Create(std::move(headings), std::move(energies),
                                     std::move(lattice_points), table->axis_);
  if (!lattice.ok()) return lattice.status();
  table->lattice_ = std::make_shared<const GainLattice>(*std::move(lattice));
  return table;
}

absl::StatusOr<GainTable> GainTable::WithMetadata(nlohmann::json metadata) const {
  if (lattice_ == nullptr) return Create(dash_, points_, std::move(metadata));
  return CreateWithLattice(dash_, points_, std::move(metadata), lattice_->points());
}

double GainTable::min_energy_to_go_ft() const { return points_.back().energy_to_go_ft; }
double GainTable::max_energy_to_go_ft() const { return points_.front().energy_to_go_ft; }

absl::StatusOr<GainQuery> GainTable::Query(double energy_to_go_ft, double heading_to_go_deg) const {
  if (!std::isfinite(energy_to_go_ft) || energy_to_go_ft < min_energy_to_go_ft() ||
      energy_to_go_ft > max_energy_to_go_ft()) {
    return absl::OutOfRangeError(absl::StrFormat(
        "energy_to_go_ft = %.6g outside the table's range [%.6g, %.6g] ft", energy_to_go_ft,
        min_energy_to_go_ft(), max_energy_to_go_ft()));
  }
  GainQuery q;
  if (lattice_ != nullptr) {
    auto lq = lattice_->Query(energy_to_go_ft, heading_to_go_deg);
    if (!lq.ok()) return lq.status();
    FillLatticeFields(*lq, &q);
    // Off heading 0 the C_L fields are the lattice's (at 0 the symmetric
    // table's, below).
    if (heading_to_go_deg != 0.0) {
      q.energy_to_go_ft = energy_to_go_ft;
      q.heading_to_go_deg = heading_to_go_deg;
      q.energy_ft = dash_.energy_ft - energy_to_go_ft;
      q.h_ft = lq->values[kLatH];
      q.gamma_rad = lq->values[kLatGamma];
      q.cl = lq->quotients.cl;
      q.dcl_dh_per_ft = lq->quotients.dcl[0];
      q.dcl_dgamma_per_rad = lq->quotients.dcl[1];
      q.exact_dcl_dh_per_ft = lq->exact.dcl[0];
      q.exact_dcl_dgamma_per_rad = lq->exact.dcl[1];
      NearestLatticeDigits(energy_to_go_ft, heading_to_go_deg, &q);
      return q;
    }
    NearestLatticeDigits(energy_to_go_ft, heading_to_go_deg, &q);
  } else if (heading_to_go_deg != 0.0) {
    return absl::OutOfRangeError(absl::StrFormat(
        "heading_to_go_deg = %.6g outside the table's range [0, 0] deg (symmetric-flight table)",
        heading_to_go_deg));
  }
  const double s = axis_.Coordinate(energy_to_go_ft);
  q.energy_to_go_ft = energy_to_go_ft;
  q.heading_to_go_deg = heading_to_go_deg;
  q.energy_ft = dash_.energy_ft - energy_to_go_ft;
  q.cl = cl_(s);
  q.h_ft = h_(s);
  q.gamma_rad = gamma_(s);
  q.dcl_dh_per_ft = dcl_dh_(s);
  q.dcl_dgamma_per_rad = dcl_dgamma_(s);
  q.exact_dcl_dh_per_ft = exact_dh_(s);
  q.exact_dcl_dgamma_per_rad = exact_dgamma_(s);
  const GridPoint* nearest = &points_.front();
  for (const GridPoint& p : points_) {
    if (std::abs(axis_.Coordinate(p.energy_to_go_ft) - s) <
        std::abs(axis_.Coordinate(nearest->energy_to_go_ft) - s)) {
      nearest = &p;
    }
  }
  q.agreement_digits_h = nearest->agreement_digits_h;
  q.agreement_digits_gamma = nearest->agreement_digits_gamma;
  return q;
}

void GainTable::FillLatticeFields(const LatticeQuery& lq, GainQuery* q) {
  q->lattice = true;
  q->values = lq;
  q->u_v = lq.values[kLatUv];
  q->u_h = lq.values[kLatUh];
  q->mu_rad = lq.quotients.mu_rad;
  q->dcl_dpsi_per_rad = lq.quotients.dcl[2];
  q->dmu_dh_rad_per_ft = lq.quotients.dmu[0];
  q->dmu_dgamma_rad_per_rad = lq.quotients.dmu[1];
  q->dmu_dpsi_rad_per_rad = lq.quotients.dmu[2];
  q->exact_dcl_dpsi_per_rad = lq.exact.dcl[2];
  q->exact_dmu_dh_rad_per_ft = lq.exact.dmu[0];
  q->exact_dmu_dgamma_rad_per_rad = lq.exact.dmu[1];
  q->exact_dmu_dpsi_rad_per_rad = lq.exact.dmu[2];
}

void GainTable::NearestLatticeDigits(double energy_to_go_ft, double heading_to_go_deg,
                                     GainQuery* q) const {
  const double s = axis_.Coordinate(energy_to_go_ft);
  const LatticePoint* nearest = nullptr;
  double best = 0.0;
  for (const LatticePoint& p : lattice_->points()) {
    // Distance in (coordinate, heading / 15 deg): a lattice spacing of the
    // default headings weighs like a unit of the coordinate.
    const double d = std::hypot(axis_.Coordinate(p.energy_to_go_ft) - s,
                                (p.heading_to_go_deg - std::abs(heading_to_go_deg)) / 15.0);
    if (nearest == nullptr || d < best) {
      nearest = &p;
      best = d;
    }
  }
  if (nearest == nullptr) return;
  q->agreement_digits_h = nearest->agreement_digits_h;
  q->agreement_digits_gamma = nearest->agreement_digits_gamma;
  q->agreement_digits_psi = nearest->agreement_digits_psi;
}

double GainTable::GuidanceCl(double energy_ft, double h_ft, double gamma_rad) const {
  const double delta =
      std::clamp(dash_.energy_ft - energy_ft, min_energy_to_go_ft(), max_energy_to_go_ft());
  const double s = axis_.Coordinate(delta);
  return cl_(s) + dcl_dh_(s) * (h_ft - h_(s)) + dcl_dgamma_(s) * (gamma_rad - gamma_(s));
}

nlohmann::json GainTable::ToJson() const {
  nlohmann::json j = metadata_;
  j["format"] = "gtgen-gain-table";
  j["format_version"] = 1;
  j["dash"] = DashToJson(dash_);
  nlohmann::json gains = nlohmann::json::array();
  if (lattice_ == nullptr) {
    for (const GridPoint& p : points_) gains.push_back(GridPointToJson(p));
  } else {
    // Every lattice point; those of heading 0 carry the symmetric table's
    // fields as they are (bit for bit).
    for (const LatticePoint& p : lattice_->points()) {
      nlohmann::json g = LatticePointToJson(p);
      if (p.heading_index == 0 && p.grid_index >= 0 &&
          p.grid_index < static_cast<int>(points_.size())) {
        const nlohmann::json symmetric = GridPointToJson(points_[p.grid_index]);
        for (const auto& [k, v] : symmetric.items()) g[k] = v;
      }
      gains.push_back(std::move(g));
    }
  }
  j["gains"] = gains;
  j["splines"] = {
      {"variable", axis_.Describe()},
      {"kind", ends_ == SplineEnds::kNotAKnot ? "cubic spline, not-a-knot ends, linear extrapolation"
                                               : "natural cubic spline, linear extrapolation"},
      {"knots", cl_.x()},
      {"cl", SplineToJson(cl_)},
      {"h_ft", SplineToJson(h_)},
      {"gamma_rad", SplineToJson(gamma_)},
      {"dcl_dh_per_ft", SplineToJson(dcl_dh_)},
      {"dcl_dgamma_per_rad", SplineToJson(dcl_dgamma_)},
      {"exact_dcl_dh_per_ft", SplineToJson(exact_dh_)},
      {"exact_dcl_dgamma_per_rad", SplineToJson(exact_dgamma_)},
  };
  j["valid_energy_to_go_ft"] = {min_energy_to_go_ft(), max_energy_to_go_ft()};
  if (lattice_ != nullptr) j["lattice_splines"] = lattice_->SplinesToJson();
  return j;
}

absl::StatusOr<GainTable> GainTable::FromJson(const nlohmann::json& j) {
  try {
    if (j.value("format", std::string()) != "gtgen-gain-table") {
      return absl::InvalidArgumentError("gain table: 'format' is not gtgen-gain-table");
    }
    auto dash = DashPointFromJson(j.at("dash"));
    if (!dash.ok()) return dash.status();
    const bool lattice = j.contains("lattice");
    std::vector<GridPoint> points;
    std::vector<LatticePoint> lattice_points;
    for (const auto& g : j.at("gains")) {
      if (lattice) lattice_points.push_back(LatticePointFromJsonOrThrow(g));
      if (!lattice || g.at("heading_index").get<int>() == 0) {
        points.push_back(GridPointFromJsonOrThrow(g));
      }
    }
    nlohmann::json meta = j;
    for (const char* k : {"format", "format_version", "dash", "gains", "splines",
                          "valid_energy_to_go_ft", "lattice_splines"}) {
      meta.erase(k);
    }
    if (lattice) {
      return CreateWithLattice(*dash, std::move(points), std::move(meta),
                               std::move(lattice_points));
    }
    return Create(*dash, std::move(points), std::move(meta));
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("gain table: %s", e.what()));
  }
}

std::string GainTable::ToCsv() const {
  std::ostringstream out;
  // Issue 15: an error-controlled table says so in '#' lines before the header
  // (fixed-grid tables keep the plain header).
  if (metadata_.is_object() && metadata_.contains("energy_grid") &&
      metadata_["energy_grid"].value("rule", std::string()) == "tolerance") {
    const nlohmann::json& g = metadata_["energy_grid"];
    out << "# energy_grid rule=tolerance points=" << points_.size() << " spline_variable=\""
        << axis_.Describe() << "\"\n";
    if (g.contains("tolerance")) out << "# tolerance " << g["tolerance"].dump() << "\n";
    if (g.contains("interpolation_error")) {
      out << "# interpolation_error " << g["interpolation_error"].dump() << "\n";
    }
  }
  if (lattice_ != nullptr) {
    // A 3-D table: one row per lattice point, every field of its `gains`
    // entry (empty for a digit count that does not apply).
    std::vector<std::string> columns;
    const std::vector<LatticePoint>& lp = lattice_->points();
    const nlohmann::json first = LatticePointToJson(lp.front());
    for (const auto& [k, v] : first.items()) columns.push_back(k);
    out << "# lattice headings_deg=" << metadata_["lattice"]["headings_deg"].dump()
        << " points=" << metadata_["lattice"]["points"].dump() << "\n";
    for (size_t c = 0; c < columns.size(); ++c) out << (c ? "," : "") << columns[c];
    out << "\n";
    for (const LatticePoint& p : lp) {
      const nlohmann::json row = LatticePointToJson(p);
      for (size_t c = 0; c < columns.size(); ++c) {
        const nlohmann::json& v = row[columns[c]];
        out << (c ? "," : "");
        if (v.is_number_integer()) {
          out << v.get<long>();
        } else if (v.is_number()) {
          out << absl::StrFormat("%.17g", v.get<double>());
        }
      }
      out << "\n";
    }
    return out.str();
  }
  out << "index,energy_ft,energy_to_go_ft,time_s,h_ft,gamma_rad,cl,dcl_dh_per_ft,"
         "dcl_dgamma_per_rad,agreement_digits_h,agreement_digits_gamma,exact_dcl_dh_per_ft,"
         "exact_dcl_dgamma_per_rad\n";
  for (const GridPoint& p : points_) {
    out << absl::StrFormat("%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.4f,%.4f,%.17g,%.17g\n",
                           p.index, p.energy_ft, p.energy_to_go_ft, p.time_s, p.h_ft,
                           p.gamma_rad, p.cl, p.dcl_dh_per_ft, p.dcl_dgamma_per_rad,
                           p.agreement_digits_h, p.agreement_digits_gamma,
                           p.exact_dcl_dh_per_ft, p.exact_dcl_dgamma_per_rad);
  }
  return out.str();
}

}  // namespace gtgen::core
