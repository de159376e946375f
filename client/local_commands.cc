// The in-process commands of gtgen: local, envelope, simulate.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <thread>
#include <fstream>
#include <map>
#include <optional>
#include <iostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/closed_loop_warning.h"
#include "client/commands.h"
#include "client/table_file.h"
#include "client/flags.h"
#include "common/cli.h"
#include "client/problem_flags.h"
#include "common/status_macros.h"
#include "core/aircraft.h"
#include "core/climb.h"
#include "core/envelope.h"
#include "core/grid_refinement.h"
#include "core/nominal.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"
#include "core/shooting.h"
#include "core/simulate.h"
#include "core/simulate_turning.h"

namespace gtgen::client {

namespace {

struct EnvelopeFlags {
  std::string aircraft;
  int samples = 40;
  bool json = false;
};

int Envelope(const EnvelopeFlags& flags) {
  auto aircraft = core::Aircraft::Load(flags.aircraft);
  if (!aircraft.ok()) return Fail(aircraft.status());
  const int* samples = &flags.samples;
  auto dash = core::FindDashPoint(*aircraft);
  if (!dash.ok()) return Fail(dash.status());
  nlohmann::json out;
  out["aircraft"] = aircraft->name();
  out["dash"] = {{"energy_ft", dash->energy_ft},     {"altitude_ft", dash->altitude_ft},
                 {"speed_ft_s", dash->speed_ft_s},   {"mach", dash->mach},
                 {"cl", dash->cl},                   {"lambda_e", dash->lambda_e},
                 {"lambda_h", dash->lambda_h},       {"lambda_gamma", dash->lambda_gamma},
                 {"newton_iterations", dash->newton_iterations}};
  nlohmann::json env = nlohmann::json::array();
  for (const auto& s : core::LevelFlightEnvelope(*aircraft, *samples)) {
    env.push_back({{"altitude_ft", s.altitude_ft},
                   {"min_speed_ft_s", s.min_speed_ft_s},
                   {"max_speed_ft_s", s.max_speed_ft_s}});
  }
  out["envelope"] = env;
  nlohmann::json climb = nlohmann::json::array();
  const double e_lo = aircraft->limits().terrain_altitude_ft + 2000.0;
  for (const auto& p : core::EnergyClimbSchedule(*aircraft, e_lo, dash->energy_ft, *samples)) {
    climb.push_back({{"energy_ft", p.energy_ft},
                     {"altitude_ft", p.altitude_ft},
                     {"speed_ft_s", p.speed_ft_s},
                     {"mach", p.mach},
                     {"specific_excess_power_ft_s", p.specific_excess_power_ft_s}});
  }
  out["energy_climb"] = climb;
  if (flags.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("dash point: E = %.1f ft, h = %.1f ft, V = %.2f ft/s, M = %.4f\n",
                dash->energy_ft, dash->altitude_ft, dash->speed_ft_s, dash->mach);
  }
  return 0;
}

// A progress bar on stderr, only when stderr is a terminal.
class ProgressBar {
 public:
  ProgressBar() : enabled_(isatty(2)) {}
  ~ProgressBar() {
    if (enabled_ && drawn_) std::cerr << "\n";
  }
  void Update(const std::string& stage, double fraction) {
    if (!enabled_) return;
    const int width = 40;
    const int filled = static_cast<int>(std::clamp(fraction, 0.0, 1.0) * width);
    std::cerr << "\r" << stage << std::string(12 - std::min<size_t>(12, stage.size()), ' ') << " ["
              << std::string(filled, '#') << std::string(width - filled, '.') << "] "
              << static_cast<int>(100.0 * fraction) << "%   " << std::flush;
    drawn_ = true;
  }

 private:
  bool enabled_;
  bool drawn_ = false;
};

// The core's defaults with the problem flags given written over them,
// validated. An explicit --final-time must be > 0 (0 is the default "auto").
absl::StatusOr<core::ProblemOptions> OptionsFromFlags(const ProblemFlags& given) {
  if (given.final_time_s && !(*given.final_time_s > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--final-time = ", *given.final_time_s, ": final_time_s must be > 0"));
  }
  // --grid N is a fixed grid of N points; without it the grid is
  // error-controlled (--table-tolerance, --max-grid-points).
  if (given.grid_points && *given.grid_points < 2) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--grid = ", *given.grid_points, ": grid_points must be >= 2 for a fixed grid (omit "
        "--grid for the error-controlled grid)"));
  }
  const core::ProblemOptions o = given.ApplyTo(core::ProblemOptions{});
  GTGEN_RETURN_IF_ERROR(core::ValidateOptions(o));
  return o;
}

// A 3-D table's lattice: points, clipping and the agreement of its gains.
void PrintLatticeSummary(const nlohmann::json& lat) {
  const nlohmann::json& n = lat["points"];
  std::printf("lattice: headings-to-go %s deg (start rule %s): %d points, %d converged, %d "
              "clipped above psi_max(e), %d failed\n",
              lat["headings_deg"].dump().c_str(), lat.value("start_rule", "").c_str(),
              n.value("lattice", 0), n.value("converged", 0), n.value("clipped", 0),
              n.value("failed", 0));
  const auto psi = lat["psi_max_deg"].get<std::vector<double>>();
  if (!psi.empty()) {
    std::printf("psi_max: %.4g deg at the largest energy-to-go, %.4g deg at the smallest\n",
                psi.front(), psi.back());
  }
  for (const auto& [name, a] : lat["agreement"].items()) {
    std::printf("  %-36s %5.1f %% of %d points\n", name.c_str(),
                100.0 * a.value("fraction", 0.0), a.value("points", 0));
  }
  for (const auto& f : lat["failed"]) {
    std::printf("  FAILED (%d, %d) energy-to-go %.6g ft, heading-to-go %.4g deg: %s\n",
                f.value("grid_index", 0), f.value("heading_index", 0),
                f.value("energy_to_go_ft", 0.0), f.value("heading_to_go_deg", 0.0),
                f.value("diagnostics", "").c_str());
  }
}

nlohmann::json SummaryJson(const core::GainTable& table) {
  const nlohmann::json doc = table.ToJson();
  nlohmann::json out;
  out["aircraft"] = doc["aircraft"]["name"];
  out["dash"] = {{"energy_ft", table.dash().energy_ft},
                 {"altitude_ft", table.dash().altitude_ft},
                 {"speed_ft_s", table.dash().speed_ft_s},
                 {"mach", table.dash().mach}};
  for (const char* k : {"liftoff_energy_ft", "final_time_s", "final_load_factor", "range_ft",
                        "hamiltonian_drift", "table_end", "solves", "options", "variable_mass",
                        "initial_weight_lbf", "final_weight_lbf", "gain_point_weight_lbf",
                        "gain_point_exact_dcl_dw_per_lbf", "energy_grid", "lattice"}) {
    if (doc.contains(k)) out[k] = doc[k];
  }
  out["gains"] = doc["gains"];
  return out;
}

struct LocalFlags {
  std::string aircraft;
  ProblemFlags problem;
  int threads = std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, 256);
  std::string out;
  bool json = false;
};


// A fixed grid (--grid N) records no interpolation error: checked here at
// kFixedGridCheckPoints energies between its knots against its nominal (as
// `gtgen check-table`, well under a second on the F-4), and said on stderr
// when it misses the default tolerance.
constexpr int kFixedGridCheckPoints = 200;
void WarnIfFixedGridIsCoarse(const core::Aircraft& aircraft, const core::GainTable& table) {
  auto error = core::CheckTableAgainstNominal(aircraft, table, kFixedGridCheckPoints, nullptr);
  if (!error.ok()) return;  // the table itself is fine; check-table reports why
  const double ratio = error->WorstRatio(core::TableTolerance());
  if (ratio <= 1.0) return;
  std::cerr << absl::StrFormat(
      "gtgen: warning: this fixed %d-point grid misses the default interpolation tolerance "
      "between its knots by %.3g x (h* %.3g ft, C_L* %.3g, dC_L/dh %.3g of the gain at %d check "
      "energies; gtgen check-table for details); the default error-controlled grid meets it\n",
      static_cast<int>(table.points().size()), ratio, error->h_ft, error->cl,
      error->dcl_dh_fraction, kFixedGridCheckPoints);
}

int Local(const LocalFlags& flags) {
  auto options = OptionsFromFlags(flags.problem);
  if (!options.ok()) return Fail(options.status());
  const int* threads = &flags.threads;
  auto aircraft = core::Aircraft::Load(flags.aircraft);
  if (!aircraft.ok()) return Fail(aircraft.status());
  ProgressBar bar;
  auto table = core::RunLocal(*aircraft, *options, *threads,
                              [&](const std::string& stage, double f) { bar.Update(stage, f); });
  if (!table.ok()) return Fail(table.status());
  if (!flags.out.empty()) {
    std::ofstream file(flags.out);
    file << table->ToJson().dump(1) << "\n";
    if (!file) return Fail(WriteError("--out", flags.out));
  }
  // A table whose recorded interpolation error misses its tolerance (an
  // error-controlled grid stopped by --max-grid-points): said on stderr,
  // whatever the output format. (A fixed grid records none.)
  if (const nlohmann::json doc = table->ToJson();
      doc.contains("energy_grid") && doc["energy_grid"].contains("tolerance_met") &&
      !doc["energy_grid"]["tolerance_met"].get<bool>()) {
    std::cerr << "gtgen: warning: the table's splines do not meet the interpolation tolerance "
                 "between the knots (see energy_grid.interpolation_error; allow more points with "
                 "--max-grid-points)\n";
  }
  if (options->grid_points > 0) WarnIfFixedGridIsCoarse(*aircraft, *table);
  if (flags.json) {
    std::cout << SummaryJson(*table).dump(2) << "\n";
  } else {
    const auto& d = table->dash();
    const nlohmann::json doc = table->ToJson();
    std::printf("dash point: E = %.1f ft, h = %.1f ft, V = %.2f ft/s, M = %.4f\n", d.energy_ft,
                d.altitude_ft, d.speed_ft_s, d.mach);
    std::printf("lift-off energy %.2f ft, final time %.2f s, final load factor %.5f\n",
                doc["liftoff_energy_ft"].get<double>(), doc["final_time_s"].get<double>(),
                doc["final_load_factor"].get<double>());
    if (doc.value("variable_mass", false)) {
      std::printf("variable mass: weight %.1f lbf at lift-off, %.1f lbf at the final time\n",
                  doc["initial_weight_lbf"].get<double>(), doc["final_weight_lbf"].get<double>());
    }
    if (doc.contains("energy_grid")) {  // issue 15
      const nlohmann::json& g = doc["energy_grid"];
      std::printf("grid: %s, %d points, splines in %s\n", g.value("rule", "").c_str(),
                  g.value("points", 0), g["axis"].value("variable", "").c_str());
      if (g.contains("interpolation_error")) {
        const nlohmann::json& e = g["interpolation_error"];
        std::printf("interpolation error at %d check points: h %.3g ft, gamma %.3g rad, "
                    "cl %.3g, dcl_dh %.3g, dcl_dgamma %.3g (fraction); tolerance %s\n",
                    g.value("check_points", 0), e.value("h_ft", 0.0), e.value("gamma_rad", 0.0),
                    e.value("cl", 0.0), e.value("dcl_dh_fraction", 0.0),
                    e.value("dcl_dgamma_fraction", 0.0),
                    g.value("tolerance_met", false) ? "met" : "NOT met");
      }
    }
    std::printf("gains from central quotients; digits_h, digits_g: the digits in which the "
                "one-sided quotients agree\n");
    std::printf("%-12s %-10s %-12s %-14s %-14s %-8s %-8s\n", "E_to_go_ft", "h_ft", "cl",
                "dcl_dh_per_ft", "dcl_dg_per_rad", "digits_h", "digits_g");
    for (const auto& p : table->points()) {
      std::printf("%-12.4g %-10.1f %-12.6f %-14.6e %-14.6e %-8.2f %-8.2f\n", p.energy_to_go_ft,
                  p.h_ft, p.cl, p.dcl_dh_per_ft, p.dcl_dgamma_per_rad, p.agreement_digits_h,
                  p.agreement_digits_gamma);
    }
    if (doc.contains("lattice")) PrintLatticeSummary(doc["lattice"]);
  }
  return 0;
}

// A closed-loop run from `start` whose range deficit is large
// (client/closed_loop_warning.h): a warning on stderr, whatever the output
// format; the check's fields go into `out` (the --json document) either way.
void WarnIfDeficitIsLarge(const core::GainTable& table, const std::string& start,
                          double range_deficit_ft, double optimal_range_ft, nlohmann::json* out) {
  const RangeDeficitCheck check = CheckRangeDeficit(table, range_deficit_ft, optimal_range_ft);
  AddRangeDeficitFields(check, out);
  if (check.large) {
    std::cerr << RangeDeficitWarning("gtgen", start, check, range_deficit_ft, optimal_range_ft)
              << "\n";
  }
}

// `gtgen simulate` on a 3-D table (core/simulate_turning.h).
int RunTurningSimulation(const core::Aircraft& aircraft, const core::GainTable& table,
                         const core::SimulationOptions& base, double heading_offset_deg,
                         bool json) {
  core::TurningSimulationOptions o;
  o.base = base;
  o.heading_offset_deg = heading_offset_deg;
  auto r = core::SimulateTurningClosedLoop(aircraft, table, o);
  if (!r.ok()) return Fail(r.status());
  auto samples = [](const std::vector<core::TurningSimulationSample>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& s : v) {
      a.push_back({{"time_s", s.time_s}, {"energy_ft", s.energy_ft}, {"h_ft", s.h_ft},
                   {"gamma_rad", s.gamma_rad}, {"heading_to_go_deg", s.heading_to_go_deg},
                   {"x_ft", s.x_ft}, {"y_ft", s.y_ft}, {"cl", s.cl}, {"mu_rad", s.mu_rad}});
    }
    return a;
  };
  nlohmann::json out = {
      {"start", {{"energy_ft", r->start_energy_ft},
                 {"h_ft", r->start_h_ft},
                 {"gamma_rad", r->start_gamma_rad},
                 {"heading_to_go_deg", r->start_heading_to_go_deg},
                 {"time_on_nominal_s", r->start_time_s},
                 {"remaining_time_s", r->remaining_time_s}}},
      {"altitude_offset_ft", base.altitude_offset_ft},
      {"gamma_offset_rad", base.gamma_offset_rad},
      {"heading_offset_deg", heading_offset_deg},
      {"guided_range_ft", r->guided_range_ft},
      {"guided_cross_range_ft", r->guided_cross_range_ft},
      {"optimal_range_ft", r->optimal_range_ft},
      {"optimal_cross_range_ft", r->optimal_cross_range_ft},
      {"range_deficit_ft", r->range_deficit_ft},
      {"range_deficit_fraction", r->range_deficit_fraction},
      {"max_altitude_difference_ft", r->max_altitude_difference_ft},
      {"guided_final", {{"energy_to_go_ft", r->guided_final_energy_to_go_ft},
                        {"heading_to_go_deg", r->guided_final_heading_to_go_deg}}},
      {"homotopy_steps", r->homotopy_steps},
      {"guided", samples(r->guided)},
      {"optimal", samples(r->optimal)}};
  WarnIfDeficitIsLarge(table,
                       absl::StrFormat("%+.0f ft, %+.3g rad, %+.4g deg off the nominal at E = "
                                       "%.1f ft",
                                       base.altitude_offset_ft, base.gamma_offset_rad,
                                       heading_offset_deg, r->start_energy_ft),
                       r->range_deficit_ft, r->optimal_range_ft, &out);
  if (json) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::printf("start E = %.1f ft, h = %.1f ft (offset %.1f ft), heading-to-go %.4g deg, "
              "remaining %.2f s\n",
              r->start_energy_ft, r->start_h_ft, base.altitude_offset_ft, heading_offset_deg,
              r->remaining_time_s);
  std::printf("guided range %.2f ft (cross-range %.2f ft), optimal %.2f ft (%.2f ft), deficit "
              "%.2f ft (%.4f%%), max |dh| %.2f ft, final heading-to-go %.4g deg\n",
              r->guided_range_ft, r->guided_cross_range_ft, r->optimal_range_ft,
              r->optimal_cross_range_ft, r->range_deficit_ft, 100.0 * r->range_deficit_fraction,
              r->max_altitude_difference_ft, r->guided_final_heading_to_go_deg);
  return 0;
}

struct SimulateFlags {
  std::string table;
  core::SimulationOptions options;
  std::optional<double> heading_offset_deg;  // given: the 3-D simulation
  bool json = false;
};

int Simulate(const SimulateFlags& flags) {
  auto file = ReadTableFile(flags.table);
  if (!file.ok()) return Fail(file.status());
  const core::GainTable* table = &file->table;
  const core::Aircraft* aircraft = &file->aircraft;
  const core::SimulationOptions& o = flags.options;
  if (flags.heading_offset_deg || table->lattice() != nullptr) {
    return RunTurningSimulation(*aircraft, *table, o, flags.heading_offset_deg.value_or(0.0),
                                flags.json);
  }
  auto r = core::SimulateClosedLoop(*aircraft, *table, o);
  if (!r.ok()) return Fail(r.status());
  auto samples = [](const std::vector<core::SimulationSample>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& s : v) {
      a.push_back({{"time_s", s.time_s}, {"energy_ft", s.energy_ft}, {"h_ft", s.h_ft},
                   {"gamma_rad", s.gamma_rad}, {"cl", s.cl}});
    }
    return a;
  };
  nlohmann::json out = {{"start", {{"energy_ft", r->start_energy_ft},
                                   {"h_ft", r->start_h_ft},
                                   {"gamma_rad", r->start_gamma_rad},
                                   {"time_on_nominal_s", r->start_time_s},
                                   {"remaining_time_s", r->remaining_time_s}}},
                        {"altitude_offset_ft", o.altitude_offset_ft},
                        {"gamma_offset_rad", o.gamma_offset_rad},
                        {"guided_range_ft", r->guided_range_ft},
                        {"optimal_range_ft", r->optimal_range_ft},
                        {"range_deficit_ft", r->range_deficit_ft},
                        {"range_deficit_fraction", r->range_deficit_ft / r->optimal_range_ft},
                        {"max_altitude_difference_ft", r->max_altitude_difference_ft},
                        {"guided_final", {{"energy_to_go_ft", r->guided_final_energy_to_go_ft},
                                          {"h_ft", r->guided_final_h_ft},
                                          {"gamma_rad", r->guided_final_gamma_rad}}},
                        {"homotopy_steps", r->homotopy_steps},
                        {"guided", samples(r->guided)},
                        {"optimal", samples(r->optimal)}};
  WarnIfDeficitIsLarge(*table,
                       absl::StrFormat("%+.0f ft, %+.3g rad off the nominal at E = %.1f ft",
                                       o.altitude_offset_ft, o.gamma_offset_rad,
                                       r->start_energy_ft),
                       r->range_deficit_ft, r->optimal_range_ft, &out);
  if (flags.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("start E = %.1f ft, h = %.1f ft (offset %.1f ft), remaining %.2f s\n",
                r->start_energy_ft, r->start_h_ft, o.altitude_offset_ft, r->remaining_time_s);
    std::printf("guided range %.2f ft, optimal %.2f ft, deficit %.2f ft (%.4f%%), max |dh| %.2f ft\n",
                r->guided_range_ft, r->optimal_range_ft, r->range_deficit_ft,
                100.0 * r->range_deficit_ft / r->optimal_range_ft, r->max_altitude_difference_ft);
  }
  return 0;
}

struct BenchFlags {
  std::string aircraft;
  int grid = core::kLegacyGridPoints;
  int threads = 2;
  bool json = false;
};

int Bench(const BenchFlags& flags) {
  auto aircraft = core::Aircraft::Load(flags.aircraft);
  if (!aircraft.ok()) return Fail(aircraft.status());
  core::ProblemOptions o;
  o.grid_points = flags.grid;
  if (absl::Status st = core::ValidateOptions(o); !st.ok()) return Fail(st);
  const int* threads = &flags.threads;
  using Clock = std::chrono::steady_clock;
  auto seconds = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  };
  // 1. The nominal from cold (dash point, continuation, lift-off, final time).
  const auto t0 = Clock::now();
  auto nominal = core::SolveNominal(*aircraft, o);
  const auto t1 = Clock::now();
  if (!nominal.ok()) return Fail(nominal.status());
  //    Again with its arcs on --threads threads; the result must not change.
  const auto t1a = Clock::now();
  auto nominal_threaded = core::SolveNominal(*aircraft, o, nullptr, *threads);
  const auto t1b = Clock::now();
  if (!nominal_threaded.ok()) return Fail(nominal_threaded.status());
  bool threaded_identical =
      nominal_threaded->solution.nodes.size() == nominal->solution.nodes.size() &&
      nominal_threaded->solution.node_times_s == nominal->solution.node_times_s;
  for (size_t k = 0; threaded_identical && k < nominal->solution.nodes.size(); ++k) {
    threaded_identical = nominal_threaded->solution.nodes[k] == nominal->solution.nodes[k];
  }
  // 2. Every neighbor solve on one thread, each against a plain integration
  //    (no sensitivities) of the same arcs: the floor of any shooting method.
  core::StateEulerSystem sys(*aircraft);
  core::ShootingOptions so;
  so.rtol = o.integration_rtol;
  so.scale = core::ShootingScale(nominal->dash);
  auto solver = core::ShootingSolver::Create(sys, so);
  if (!solver.ok()) return Fail(solver.status());
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
  };
  struct NeighborBench {
    std::vector<double> wall, ratio, rhs, jac, iterations;
    std::map<std::pair<int, int>, double> cl0;  // (grid index, perturbation) -> C_L(t_0)
  };
  auto bench_neighbors = [&](const core::NeighborSolveOptions& opts,
                             NeighborBench* b) -> absl::Status {
    for (const core::NeighborTask& task : core::PlanNeighborTasks(*nominal)) {
      if (task.perturbation == core::Perturbation::kCenter) continue;
      const core::NeighborResult r = core::SolveNeighbor(*aircraft, o, *nominal, task, opts);
      if (!r.report.converged()) {
        return absl::InternalError(
            absl::StrCat("bench: neighbor solve did not converge: ", r.report.message));
      }
      const auto p0 = Clock::now();
      for (int j = 0; j < r.solution.arcs(); ++j) {
        core::Vec6 y1;
        absl::Status st = (*solver)->IntegrateArc(r.solution.node_times_s[j], r.solution.nodes[j],
                                                  r.solution.node_times_s[j + 1], &y1, nullptr);
        if (!st.ok()) return st;
      }
      const double plain = seconds(p0, Clock::now());
      b->wall.push_back(r.report.wall_s);
      b->ratio.push_back(r.report.wall_s / plain);
      b->iterations.push_back(r.report.iterations);
      b->rhs.push_back(static_cast<double>(r.report.rhs_evaluations));
      b->jac.push_back(static_cast<double>(r.report.jacobian_evaluations));
      b->cl0[{task.grid_index, static_cast<int>(task.perturbation)}] = r.cl0;
    }
    return absl::OkStatus();
  };
  // The tables' method (chord steps, the default), then damped Newton beside it.
  NeighborBench chord, newton;
  if (absl::Status st = bench_neighbors({}, &chord); !st.ok()) return Fail(st);
  core::NeighborSolveOptions newton_options;
  newton_options.chord = false;
  if (absl::Status st = bench_neighbors(newton_options, &newton); !st.ok()) return Fail(st);
  const std::vector<double>& wall = chord.wall;
  // 3. The whole table in process.
  const auto t2 = Clock::now();
  auto table = core::RunLocal(*aircraft, o, *threads);
  const auto t3 = Clock::now();
  if (!table.ok()) return Fail(table.status());
  // 4. The minimum-time climb (Bryson's problem) from cold: median of 3.
  std::vector<double> climb_wall;
  int climb_iterations = 0;
  double climb_tf = 0.0;
  for (int k = 0; k < 3 && aircraft->specific_impulse_s() > 0.0; ++k) {
    core::ClimbProblem cp = core::BrysonMinTimeClimb();
    cp.initial_weight_lbf = aircraft->weight_lbf();
    auto c = core::SolveMinTimeClimb(*aircraft, cp);
    if (!c.ok()) return Fail(c.status());
    if (!c->converged) {
      return Fail(absl::InternalError(absl::StrCat("bench: minimum-time climb: ", c->message)));
    }
    climb_wall.push_back(c->wall_s);
    climb_iterations = c->iterations;
    climb_tf = c->final_time_s;
  }
  // Central quotients of both methods against the table's exact gains
  // (implicit-function theorem, good to ~1e-11 relative: docs/accuracy.md).
  auto gain_errors = [&](const NeighborBench& b) {
    std::vector<double> eh, eg;
    for (const core::GridPoint& g : table->points()) {
      auto cl = [&](core::Perturbation p) {
        return b.cl0.at({g.index, static_cast<int>(p)});
      };
      const double dh = (cl(core::Perturbation::kPlusH) - cl(core::Perturbation::kMinusH)) /
                        (2.0 * o.delta_h_ft);
      const double dg = (cl(core::Perturbation::kPlusGamma) - cl(core::Perturbation::kMinusGamma)) /
                        (2.0 * o.delta_gamma_rad);
      eh.push_back(std::abs(dh - g.exact_dcl_dh_per_ft) / std::abs(g.exact_dcl_dh_per_ft));
      eg.push_back(std::abs(dg - g.exact_dcl_dgamma_per_rad) / std::abs(g.exact_dcl_dgamma_per_rad));
    }
    return nlohmann::json{
        {"dh_median", median(eh)},
        {"dh_max", *std::max_element(eh.begin(), eh.end())},
        {"dgamma_median", median(eg)},
        {"dgamma_max", *std::max_element(eg.begin(), eg.end())}};
  };
  auto summary = [&](const NeighborBench& b) {
    return nlohmann::json{
        {"solve_median_s", median(b.wall)},
        {"solve_max_s", *std::max_element(b.wall.begin(), b.wall.end())},
        {"iterations_median", median(b.iterations)},
        {"rhs_evaluations_median", median(b.rhs)},
        {"jacobian_evaluations_median", median(b.jac)},
        {"integration_equivalents", median(b.ratio)},
        {"central_vs_exact", gain_errors(b)}};
  };
  nlohmann::json out = {
      {"aircraft", aircraft->name()},
      {"min_time_climb_s", median(climb_wall)},
      {"min_time_climb_newton_iterations", climb_iterations},
      {"min_time_climb_final_time_s", climb_tf},
      {"grid_points", o.grid_points},
      {"neighbor_solves", wall.size()},
      {"neighbor_solve_median_s", median(wall)},
      {"neighbor_solve_max_s", wall.empty() ? 0.0 : *std::max_element(wall.begin(), wall.end())},
      {"neighbor_method", "chord"},
      // Chord steps are simplified Newton iterations; the key keeps its name
      // so that runs stay comparable.
      {"neighbor_newton_iterations_median", median(chord.iterations)},
      {"neighbor_rhs_evaluations_median", median(chord.rhs)},
      {"neighbor_jacobian_evaluations_median", median(chord.jac)},
      {"neighbor_integration_equivalents", median(chord.ratio)},
      {"neighbor_central_vs_exact", gain_errors(chord)},
      {"newton_neighbor", summary(newton)},
      {"nominal_s", seconds(t0, t1)},
      {"nominal_solves", nominal->statistics.solves},
      {"nominal_threaded_s", seconds(t1a, t1b)},
      {"nominal_threaded_identical", threaded_identical},
      {"table_local_s", seconds(t2, t3)},
      {"table_local_threads", *threads}};
  if (flags.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    for (auto it = out.begin(); it != out.end(); ++it) std::cout << it.key() << " " << *it << "\n";
  }
  return 0;
}

}  // namespace

Command EnvelopeCommand() {
  return {"envelope", "the dash point, the level-flight envelope and the energy-climb schedule",
          [](CLI::App* app) -> CommandMain {
            auto f = std::make_shared<EnvelopeFlags>();
            AddAircraftFlag(app, &f->aircraft);
            app->add_option("--samples", f->samples,
                            "points of the envelope and of the energy-climb schedule")
                ->type_name("N")->check(cli::Integer(2, 100000))->capture_default_str();
            AddJsonFlag(app, &f->json, "print everything as JSON (else the dash point only)");
            return [f] { return Envelope(*f); };
          }};
}

Command LocalCommand() {
  return {"local", "make a gain table in this process (no server)",
          [](CLI::App* app) -> CommandMain {
            auto f = std::make_shared<LocalFlags>();
            AddAircraftFlag(app, &f->aircraft);
            AddProblemFlags(app, &f->problem, /*with_reuse_nominal=*/false);
            AddThreadsFlag(app, &f->threads, "threads of the neighbor solves (default: the cores)")
                ->default_str("");
            app->add_option("--out", f->out, "write the table document (JSON) to FILE")
                ->type_name("FILE");
            AddJsonFlag(app, &f->json, "print a summary with the gains as JSON (else a text table)");
            return [f] { return Local(*f); };
          }};
}

Command SimulateCommand() {
  return {"simulate", "fly a table closed loop from an offset start against the optimal path",
          [](CLI::App* app) -> CommandMain {
            auto f = std::make_shared<SimulateFlags>();
            app->add_option("--table", f->table, "a table file (gtgen local --out, gtgen export)")
                ->type_name("FILE")->required();
            app->add_option("--altitude-offset", f->options.altitude_offset_ft,
                            "altitude offset of the start from the nominal [ft]")
                ->type_name("FT")->check(cli::Number())->capture_default_str();
            app->add_option("--gamma-offset", f->options.gamma_offset_rad,
                            "path-angle offset of the start [rad]")
                ->type_name("RAD")->check(cli::Number())->capture_default_str();
            app->add_option("--energy", f->options.energy_ft,
                            "energy of the start [ft]; 0: the lowest grid energy where the offset state is flyable")
                ->type_name("FT")->check(cli::Number())->capture_default_str();
            app->add_option("--heading-offset-deg", f->heading_offset_deg,
                            "heading offset of the start [deg]: the 3-D simulation (a 3-D table "
                            "is always simulated in 3-D)")
                ->type_name("DEG")->default_str("0")->check(cli::Number());
            AddJsonFlag(app, &f->json, "print the result with both paths as JSON (else a summary)");
            return [f] { return Simulate(*f); };
          }};
}

Command BenchCommand() {
  return {"bench", "time the nominal, the neighbor solves, a whole table and the climb",
          [](CLI::App* app) -> CommandMain {
            auto f = std::make_shared<BenchFlags>();
            AddAircraftFlag(app, &f->aircraft);
            app->add_option("--grid", f->grid, "a fixed energy grid of N points")
                ->type_name("N")->check(cli::Integer(-1000000000L, 1000000000L))
                ->capture_default_str();
            AddThreadsFlag(app, &f->threads, "threads of the threaded nominal and of the table");
            AddJsonFlag(app, &f->json, "print the figures as JSON (else one per line)");
            return [f] { return Bench(*f); };
          }};
}

}  // namespace gtgen::client
