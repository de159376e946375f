#include "client/report.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_format.h"
#include "client/closed_loop_warning.h"
#include "client/flags.h"
#include "client/svg_plot.h"
#include "core/dynamics.h"
#include "core/envelope.h"
#include "core/simulate.h"
#include "core/simulate_turning.h"
#include "core/units.h"

namespace gtgen::client {
namespace {

using Style = PlotSeries::Style;
constexpr double kClimbStartAboveTerrainFt = 2000.0;  // as gtgen envelope
constexpr const char* kQuotientColor = "#1f77b4";
constexpr const char* kExactColor = "#d62728";
const char* const kColumnColors[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                     "#8c564b", "#e377c2", "#17becf"};
constexpr int kColumnColorCount = sizeof(kColumnColors) / sizeof(kColumnColors[0]);

// Energy-to-go [ft] of `n` points evenly spaced in the table's spline
// coordinate over its valid range (dense where the gains change fast).
std::vector<double> CurveEnergiesToGo(const core::GainTable& t, int n) {
  const core::EnergyAxis& axis = t.axis();
  const double lo = t.min_energy_to_go_ft(), hi = t.max_energy_to_go_ft();
  const double c0 = axis.Coordinate(lo), c1 = axis.Coordinate(hi);
  std::vector<double> out;
  for (int k = 0; k < n; ++k) {
    const double c = c0 + (c1 - c0) * k / (n - 1);
    out.push_back(std::clamp(axis.EnergyToGo(c), lo, hi));
  }
  return out;
}

struct Curves {  // the spline of every function at CurveEnergiesToGo
  std::vector<double> energy_ft, ln_delta, h_ft, gamma_deg, cl, load_factor;
  std::vector<double> dcl_dh, dcl_dgamma, exact_dh, exact_dgamma;
};

double LoadFactor(const core::StateEulerSystem& sys, const core::Aircraft& a, double e, double h,
                  double cl) {
  const core::FlightPoint<double> p = sys.Flight(e, h);
  return p.qbar_psf * a.wing_area_ft2() * cl / a.weight_lbf();
}

Curves SplineCurves(const TableFile& f, int n) {
  Curves c;
  core::StateEulerSystem sys(f.aircraft);
  for (double delta : CurveEnergiesToGo(f.table, n)) {
    auto q = f.table.Query(delta);
    if (!q.ok()) continue;
    c.energy_ft.push_back(q->energy_ft);
    c.ln_delta.push_back(std::log(delta));
    c.h_ft.push_back(q->h_ft);
    c.gamma_deg.push_back(q->gamma_rad / core::kRadPerDeg);
    c.cl.push_back(q->cl);
    c.load_factor.push_back(LoadFactor(sys, f.aircraft, q->energy_ft, q->h_ft, q->cl));
    c.dcl_dh.push_back(q->dcl_dh_per_ft);
    c.dcl_dgamma.push_back(q->dcl_dgamma_per_rad);
    c.exact_dh.push_back(q->exact_dcl_dh_per_ft);
    c.exact_dgamma.push_back(q->exact_dcl_dgamma_per_rad);
  }
  return c;
}

// A field of every grid point.
template <typename F>
std::vector<double> Knots(const core::GainTable& t, F field) {
  std::vector<double> v;
  for (const core::GridPoint& p : t.points()) v.push_back(field(p));
  return v;
}

std::string Section(const std::string& id, const std::string& title, const std::string& body) {
  return absl::StrFormat("<section id=\"%s\">\n<h2>%s</h2>\n%s</section>\n", id, EscapeXml(title),
                         body);
}

std::string Figure(const Plot& plot, const std::string& caption) {
  return "<figure>" + RenderSvg(plot) + "<figcaption>" + EscapeXml(caption) +
         "</figcaption></figure>\n";
}

std::string EnvelopePlot(const TableFile& f, const ReportOptions& o) {
  Plot p{"plot-envelope", "Level-flight envelope, energy climb and nominal path",
         "speed V [ft/s]", "altitude h [ft]"};
  PlotSeries lo{"envelope (min speed)", {}, {}, Style::kLine, "#555"};
  PlotSeries hi{"envelope (max speed)", {}, {}, Style::kLine, "#000"};
  for (const core::EnvelopeSample& s : core::LevelFlightEnvelope(f.aircraft, o.envelope_samples)) {
    lo.x.push_back(s.min_speed_ft_s);
    lo.y.push_back(s.altitude_ft);
    hi.x.push_back(s.max_speed_ft_s);
    hi.y.push_back(s.altitude_ft);
  }
  const core::DashPoint& dash = f.table.dash();
  PlotSeries climb{"energy-climb schedule", {}, {}, Style::kLine, "#2ca02c", true};
  const double e_lo = f.aircraft.limits().terrain_altitude_ft + kClimbStartAboveTerrainFt;
  for (const auto& c : core::EnergyClimbSchedule(f.aircraft, e_lo, dash.energy_ft,
                                                 o.envelope_samples)) {
    climb.x.push_back(c.speed_ft_s);
    climb.y.push_back(c.altitude_ft);
  }
  auto speed = [](double e, double h) { return std::sqrt(2.0 * core::kGravityFtPerS2 * (e - h)); };
  PlotSeries nominal{"nominal path", {}, {}, Style::kLine, kExactColor};
  const nlohmann::json& meta = f.table.metadata();
  if (meta.contains("nominal") && meta["nominal"].contains("solution")) {
    for (const auto& node : meta["nominal"]["solution"].value("nodes", nlohmann::json::array())) {
      nominal.x.push_back(speed(node.at(0).get<double>(), node.at(1).get<double>()));
      nominal.y.push_back(node.at(1).get<double>());
    }
  }
  nominal.x.push_back(dash.speed_ft_s);
  nominal.y.push_back(dash.altitude_ft);
  PlotSeries grid{"grid points", {}, {}, Style::kMarkers, kQuotientColor};
  for (const core::GridPoint& g : f.table.points()) {
    grid.x.push_back(speed(g.energy_ft, g.h_ft));
    grid.y.push_back(g.h_ft);
  }
  PlotSeries dash_point{"dash point", {dash.speed_ft_s}, {dash.altitude_ft}, Style::kMarkers,
                        "#ff7f0e"};
  p.series = {lo, hi, climb, nominal, grid, dash_point};
  return Figure(p, absl::StrFormat("Dash point: h = %.0f ft, V = %.1f ft/s (Mach %.3f), E = %.1f "
                                   "ft (report Fig. 2.27).",
                                   dash.altitude_ft, dash.speed_ft_s, dash.mach, dash.energy_ft));
}

// One plot of a state against energy: the spline and the grid points.
std::string StatePlot(const std::string& id, const std::string& title, const std::string& ylabel,
                      const std::vector<double>& ex, const std::vector<double>& ey,
                      const std::vector<double>& kx, const std::vector<double>& ky,
                      const std::string& caption) {
  Plot p{id, title, "energy E [ft]", ylabel};
  p.series = {{"spline", ex, ey, Style::kLine, kQuotientColor},
              {"grid points", kx, ky, Style::kMarkers, kExactColor}};
  return Figure(p, caption);
}

std::string StatePlots(const TableFile& f, const Curves& c) {
  const core::GainTable& t = f.table;
  core::StateEulerSystem sys(f.aircraft);
  const std::vector<double> ke = Knots(t, [](const core::GridPoint& g) { return g.energy_ft; });
  std::string out;
  out += StatePlot("plot-h", "Nominal altitude h*(E)", "h* [ft]", c.energy_ft, c.h_ft, ke,
                   Knots(t, [](const core::GridPoint& g) { return g.h_ft; }), "Report Fig. 2.19.");
  out += StatePlot("plot-gamma", "Nominal path angle gamma*(E)", "gamma* [deg]", c.energy_ft,
                   c.gamma_deg, ke,
                   Knots(t, [](const core::GridPoint& g) { return g.gamma_rad / core::kRadPerDeg; }),
                   "Report Fig. 2.20.");
  out += StatePlot("plot-load-factor", "Load factor n = L/W on the nominal", "n [1]", c.energy_ft,
                   c.load_factor, ke,
                   Knots(t, [&](const core::GridPoint& g) {
                     return LoadFactor(sys, f.aircraft, g.energy_ft, g.h_ft, g.cl);
                   }),
                   "Report Fig. 2.21.");
  out += StatePlot("plot-cl", "Nominal lift coefficient C_L*(E)", "C_L* [1]", c.energy_ft, c.cl,
                   ke, Knots(t, [](const core::GridPoint& g) { return g.cl; }),
                   "Report Fig. 2.22.");
  return out;
}

// A gain against x (energy or ln energy-to-go): its spline, the exact gains'
// spline, the quotients and the exact gains at the grid points.
std::string GainPlot(const std::string& id, const std::string& title, const std::string& xlabel,
                     const std::string& ylabel, const std::vector<double>& cx,
                     const std::vector<double>& spline, const std::vector<double>& exact_spline,
                     const std::vector<double>& kx, const std::vector<double>& quotients,
                     const std::vector<double>& exact, const std::string& caption) {
  Plot p{id, title, xlabel, ylabel};
  PlotSeries q{"central quotient (grid)", kx, quotients, Style::kMarkers, kQuotientColor};
  q.hollow = true;
  p.series = {{"spline of the quotients", cx, spline, Style::kLine, kQuotientColor},
              {"spline of the exact gains", cx, exact_spline, Style::kLine, kExactColor, true},
              q, {"exact gain (grid)", kx, exact, Style::kMarkers, kExactColor}};
  return Figure(p, caption);
}

std::string GainPlots(const core::GainTable& t, const Curves& c) {
  const std::vector<double> ke = Knots(t, [](const core::GridPoint& g) { return g.energy_ft; });
  const std::vector<double> kl =
      Knots(t, [](const core::GridPoint& g) { return std::log(g.energy_to_go_ft); });
  const std::vector<double> qh = Knots(t, [](const core::GridPoint& g) { return g.dcl_dh_per_ft; });
  const std::vector<double> qg =
      Knots(t, [](const core::GridPoint& g) { return g.dcl_dgamma_per_rad; });
  const std::vector<double> eh =
      Knots(t, [](const core::GridPoint& g) { return g.exact_dcl_dh_per_ft; });
  const std::vector<double> eg =
      Knots(t, [](const core::GridPoint& g) { return g.exact_dcl_dgamma_per_rad; });
  const std::string e = "energy E [ft]", l = "ln(energy-to-go E_d - E [ft])";
  const std::string h = "dC_L/dh [1/ft]", g = "dC_L/dgamma [1/rad]";
  std::string out;
  out += GainPlot("plot-gain-h-energy", "Altitude gain against energy", e, h, c.energy_ft,
                  c.dcl_dh, c.exact_dh, ke, qh, eh, "Report Fig. 2.36.");
  out += GainPlot("plot-gain-gamma-energy", "Path-angle gain against energy", e, g, c.energy_ft,
                  c.dcl_dgamma, c.exact_dgamma, ke, qg, eg, "Report Fig. 2.37.");
  out += GainPlot("plot-gain-h-lnetg", "Altitude gain against ln(energy-to-go)", l, h, c.ln_delta,
                  c.dcl_dh, c.exact_dh, kl, qh, eh, "Report Fig. 2.38.");
  out += GainPlot("plot-gain-gamma-lnetg", "Path-angle gain against ln(energy-to-go)", l, g,
                  c.ln_delta, c.dcl_dgamma, c.exact_dgamma, kl, qg, eg, "Report Fig. 2.39.");
  Plot digits{"plot-agreement-digits",
              "Agreement digits of the one-sided quotients", e, "digits [1]"};
  digits.series = {
      {"altitude gain", ke, Knots(t, [](const core::GridPoint& p) { return p.agreement_digits_h; }),
       Style::kLineAndMarkers, kQuotientColor},
      {"path-angle gain", ke,
       Knots(t, [](const core::GridPoint& p) { return p.agreement_digits_gamma; }),
       Style::kLineAndMarkers, kExactColor}};
  out += Figure(digits, "-log10 |q+ - q-| / |q| per grid point (report §2.8.1: 4 to 6 figures).");
  Plot diff{"plot-exact-vs-quotient",
            "Relative difference of the central quotient from the exact gain", e,
            "|q - exact| / |exact| [1]"};
  auto rel = [](double q, double x) { return x == 0.0 ? NAN : std::abs(q - x) / std::abs(x); };
  PlotSeries dh{"altitude gain", ke, {}, Style::kLineAndMarkers, kQuotientColor};
  PlotSeries dg{"path-angle gain", ke, {}, Style::kLineAndMarkers, kExactColor};
  for (size_t k = 0; k < qh.size(); ++k) {
    dh.y.push_back(rel(qh[k], eh[k]));
    dg.y.push_back(rel(qg[k], eg[k]));
  }
  diff.series = {dh, dg};
  out += Figure(diff, "The exact (implicit-function) gains beside the difference quotients.");
  return out;
}

struct ClosedLoopRun {
  double offset_ft = 0.0;
  bool ok = false;
  std::string error;
  double seconds = 0.0;
  double start_energy_ft = 0.0, start_h_ft = 0.0;
  double guided_range_ft = 0.0, optimal_range_ft = 0.0, deficit_ft = 0.0;
  double max_dh_ft = 0.0;
  int homotopy_steps = 0;
  std::vector<double> guided_e, guided_h, optimal_e, optimal_h;
};

template <typename Result>
void FillRun(const Result& r, ClosedLoopRun* run) {
  run->ok = true;
  run->start_energy_ft = r.start_energy_ft;
  run->start_h_ft = r.start_h_ft;
  run->guided_range_ft = r.guided_range_ft;
  run->optimal_range_ft = r.optimal_range_ft;
  run->deficit_ft = r.range_deficit_ft;
  run->max_dh_ft = r.max_altitude_difference_ft;
  run->homotopy_steps = r.homotopy_steps;
  for (const auto& s : r.guided) {
    run->guided_e.push_back(s.energy_ft);
    run->guided_h.push_back(s.h_ft);
  }
  for (const auto& s : r.optimal) {
    run->optimal_e.push_back(s.energy_ft);
    run->optimal_h.push_back(s.h_ft);
  }
}

ClosedLoopRun FlyFrom(const TableFile& f, double offset_ft) {
  ClosedLoopRun run;
  run.offset_ft = offset_ft;
  core::SimulationOptions o;
  o.altitude_offset_ft = offset_ft;
  const auto t0 = std::chrono::steady_clock::now();
  if (f.table.lattice() != nullptr) {
    core::TurningSimulationOptions to;
    to.base = o;
    auto r = core::SimulateTurningClosedLoop(f.aircraft, f.table, to);
    if (r.ok()) FillRun(*r, &run); else run.error = r.status().ToString();
  } else {
    auto r = core::SimulateClosedLoop(f.aircraft, f.table, o);
    if (r.ok()) FillRun(*r, &run); else run.error = r.status().ToString();
  }
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return run;
}

// Issue 20: the page's warning of run `r` if its range deficit is large
// (client/closed_loop_warning.h), also added to *findings (if not null); ""
// otherwise.
std::string LargeDeficitWarning(const TableFile& f, const ClosedLoopRun& r,
                                ReportFindings* findings) {
  const RangeDeficitCheck check = CheckRangeDeficit(f.table, r.deficit_ft, r.optimal_range_ft);
  if (!check.large) return "";
  const std::string warning = RangeDeficitWarning(
      "gtgen report",
      absl::StrFormat("%+.0f ft off the nominal at E = %.1f ft", r.offset_ft, r.start_energy_ft),
      check, r.deficit_ft, r.optimal_range_ft);
  if (findings != nullptr) {
    findings->large_range_deficits.push_back({r.offset_ft, check.deficit_fraction, warning});
  }
  return "<p class=\"failure\">" + EscapeXml(warning) + "</p>\n";
}

std::string ClosedLoopSection(const TableFile& f, const Curves& c, const ReportOptions& o,
                              ReportFindings* findings) {
  std::string figures, rows, warnings;
  for (double offset : o.altitude_offsets_ft) {
    const ClosedLoopRun r = FlyFrom(f, offset);
    if (!r.ok) {
      rows += absl::StrFormat("<tr class=\"failure\"><td>%+.0f</td><td colspan=\"8\">%s</td></tr>\n",
                              offset, EscapeXml(r.error));
      continue;
    }
    rows += absl::StrFormat(
        "<tr><td>%+.0f</td><td>%.1f</td><td>%.1f</td><td>%.1f</td><td>%.1f</td><td>%.2f</td>"
        "<td>%.3g</td><td>%.1f</td><td>%.1f</td></tr>\n",
        offset, r.start_energy_ft, r.start_h_ft, r.guided_range_ft, r.optimal_range_ft,
        r.deficit_ft, r.deficit_ft / r.optimal_range_ft, r.max_dh_ft, r.seconds);
    warnings += LargeDeficitWarning(f, r, findings);
    Plot p{absl::StrFormat("plot-closed-loop-%s%.0f", offset < 0 ? "m" : "p", std::abs(offset)),
           absl::StrFormat("Closed loop from %+.0f ft off the nominal", offset), "energy E [ft]",
           "altitude h [ft]"};
    p.series = {{"nominal h*(E)", c.energy_ft, c.h_ft, Style::kLine, "#555", true},
                {"guided (gain table)", r.guided_e, r.guided_h, Style::kLine, kQuotientColor},
                {"optimal from the same state", r.optimal_e, r.optimal_h, Style::kLine,
                 kExactColor, true}};
    figures += Figure(p, absl::StrFormat("Start E = %.1f ft, h = %.1f ft; range deficit %.2f ft "
                                         "(report Figs. 2.42-2.46).",
                                         r.start_energy_ft, r.start_h_ft, r.deficit_ft));
  }
  const std::string table =
      "<table><tr><th>altitude offset [ft]</th><th>start E [ft]</th><th>start h [ft]</th>"
      "<th>guided range [ft]</th><th>optimal range [ft]</th><th>range deficit [ft]</th>"
      "<th>deficit / optimal [1]</th><th>max |h - h_opt| [ft]</th><th>wall time [s]</th></tr>\n" +
      rows + "</table>\n";
  return Section("closed-loop", "Closed-loop checks (gtgen simulate)", table + warnings + figures);
}

// 3-D table: each gain per heading-to-go column, the spline at that heading.
std::string LatticeSection(const core::GainTable& t, const ReportOptions& o) {
  const core::GainLattice* lattice = t.lattice();
  struct Gain {
    std::string id, title, unit;
    double core::GainQuery::*field;
  };
  const std::vector<Gain> gains = {
      {"plot-lattice-gain-h", "dC_L/dh per heading-to-go", "dC_L/dh [1/ft]",
       &core::GainQuery::dcl_dh_per_ft},
      {"plot-lattice-gain-gamma", "dC_L/dgamma per heading-to-go", "dC_L/dgamma [1/rad]",
       &core::GainQuery::dcl_dgamma_per_rad},
      {"plot-lattice-gain-psi", "dC_L/dpsi per heading-to-go", "dC_L/dpsi [1/rad]",
       &core::GainQuery::dcl_dpsi_per_rad}};
  std::string out;
  for (const Gain& g : gains) {
    Plot p{g.id, g.title, "energy E [ft]", g.unit};
    for (int j = 0; j < lattice->columns(); ++j) {
      const double heading = lattice->headings_deg()[j];
      PlotSeries curve{absl::StrFormat("psi = %g deg", heading), {}, {}, Style::kLine};
      for (double delta : CurveEnergiesToGo(t, o.curve_samples)) {
        auto q = t.Query(delta, heading);
        if (!q.ok()) continue;
        curve.x.push_back(q->energy_ft);
        curve.y.push_back((*q).*(g.field));
      }
      const std::string color = kColumnColors[j % kColumnColorCount];
      curve.color = color;
      PlotSeries knots{"", {}, {}, Style::kMarkers, color};
      for (const core::LatticePoint& lp : lattice->points()) {
        if (lp.heading_index != j || lp.grid_index >= lattice->column_points(j)) continue;
        auto q = t.Query(lp.energy_to_go_ft, heading);
        if (!q.ok()) continue;
        knots.x.push_back(q->energy_ft);
        knots.y.push_back((*q).*(g.field));
      }
      p.series.push_back(curve);
      p.series.push_back(knots);
    }
    out += Figure(p, "One curve per heading-to-go column of the lattice; markers at its points.");
  }
  return Section("lattice", "3-D table: gains per heading-to-go", out);
}

std::string JsonRows(const nlohmann::json& j, const std::string& prefix = "") {
  std::string rows;
  for (const auto& [k, v] : j.items()) {
    if (v.is_object() && !v.empty()) {
      rows += JsonRows(v, prefix + k + ".");
      continue;
    }
    std::string text = v.dump();
    if (text.size() > 160) text = text.substr(0, 157) + "...";
    rows += "<tr><th>" + EscapeXml(prefix + k) + "</th><td>" + EscapeXml(text) + "</td></tr>\n";
  }
  return rows;
}

std::string KeyTable(const nlohmann::json& j) {
  return "<table class=\"kv\">\n" + JsonRows(j) + "</table>\n";
}

std::string ParametersSection(const ReportInput& in) {
  std::string body;
  if (!in.job.is_null()) {
    nlohmann::json job = in.job;
    job.erase("grid");
    body += "<h3>Job</h3>\n" + KeyTable(job);
    const auto ms = [&](const char* k) { return in.job.value(k, int64_t{0}); };
    nlohmann::json phases = nlohmann::json::object();
    if (ms("started_unix_ms") && ms("created_unix_ms")) {
      phases["queued_s"] = (ms("started_unix_ms") - ms("created_unix_ms")) / 1000.0;
    }
    if (ms("nominals_done_unix_ms") && ms("started_unix_ms")) {
      phases["nominal_s"] = (ms("nominals_done_unix_ms") - ms("started_unix_ms")) / 1000.0;
    }
    if (ms("finished_unix_ms") && ms("nominals_done_unix_ms")) {
      phases["neighbors_s"] = (ms("finished_unix_ms") - ms("nominals_done_unix_ms")) / 1000.0;
    }
    if (ms("finished_unix_ms") && ms("started_unix_ms")) {
      phases["total_s"] = (ms("finished_unix_ms") - ms("started_unix_ms")) / 1000.0;
    }
    body += "<h3>Timings per phase</h3>\n" + KeyTable(phases);
  }
  if (in.table != nullptr) {
    const nlohmann::json& m = in.table->table.metadata();
    nlohmann::json summary = nlohmann::json::object();
    for (const char* k : {"options", "final_time_s", "range_ft", "liftoff_energy_ft",
                          "hamiltonian_drift", "variable_mass", "table_end", "solves"}) {
      if (m.contains(k)) summary[k] = m[k];
    }
    summary["aircraft"] = in.table->aircraft.name();
    summary["spline_variable"] = in.table->table.axis().Describe();
    summary["grid_points"] = in.table->table.points().size();
    summary["valid_energy_to_go_ft"] = {in.table->table.min_energy_to_go_ft(),
                                        in.table->table.max_energy_to_go_ft()};
    body += "<h3>Table parameters and solve statistics</h3>\n" + KeyTable(summary);
    nlohmann::json grid = m.value("energy_grid", nlohmann::json::object());
    if (grid.is_object()) grid.erase("axis");
    body += "<h3>Energy grid and interpolation error</h3>\n";
    body += grid.empty() ? "<p>Fixed grid: the interpolation error was not estimated (an "
                           "error-controlled table, --table-tolerance, records it).</p>\n"
                         : KeyTable(grid);
  }
  return Section("parameters", "Parameters, solve statistics, timings", body);
}

std::string FailureSection(const ReportInput& in) {
  std::string body;
  if (!in.failure.empty()) {
    body += "<p class=\"failure\"><strong>" + EscapeXml(in.failure) + "</strong></p>\n";
  }
  if (!in.job.is_null() && in.job.value("tasks_failed", 0) > 0) {
    body += absl::StrFormat("<p class=\"failure\">%d task(s) failed.</p>\n",
                            in.job.value("tasks_failed", 0));
  }
  if (body.empty()) return "";
  return Section("failures", "Failures", body);
}

constexpr const char* kStyle =
    "body{font-family:sans-serif;margin:1em auto;max-width:1320px;padding:0 1em;color:#222}"
    "figure{display:inline-block;width:calc(50% - 1.2em);min-width:420px;margin:0.5em;"
    "vertical-align:top}figcaption{font-size:0.85em;color:#555}"
    "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;"
    "font-size:0.85em;text-align:left}.failure{color:#b00}";

}  // namespace

std::string RenderReport(const ReportInput& in, const ReportOptions& o, ReportFindings* findings) {
  std::string body = "<h1>" + EscapeXml(in.title) + "</h1>\n";
  body += FailureSection(in);
  if (in.table != nullptr) {
    const Curves c = SplineCurves(*in.table, o.curve_samples);
    body += Section("envelope", "Envelope and nominal path", EnvelopePlot(*in.table, o));
    body += Section("states", "Nominal states and control against energy",
                    StatePlots(*in.table, c));
    body += Section("gains", "Feedback gains", GainPlots(in.table->table, c));
    if (in.table->table.lattice() != nullptr) body += LatticeSection(in.table->table, o);
    body += ClosedLoopSection(*in.table, c, o, findings);
  } else {
    body += "<p class=\"failure\">No gain table: nothing to plot.</p>\n";
  }
  body += ParametersSection(in);
  return "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>gtgen report: " +
         EscapeXml(in.title) + "</title>\n<meta name=\"viewport\" content=\"width=device-width\">\n"
         "<style>" + kStyle + "</style></head>\n<body>\n" + body + "</body></html>\n";
}

absl::Status WriteReport(const std::string& dir, const std::string& html) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  const std::string path = (std::filesystem::path(dir) / "index.html").string();
  std::ofstream out(path, std::ios::binary);
  out << html;
  if (!out) return WriteError("--out", path);
  return absl::OkStatus();
}

}  // namespace gtgen::client
