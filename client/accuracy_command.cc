// `gtgen accuracy`: how the gains depend on the perturbation sizes Δh, Δγ and
// on the integration tolerance (issue 5; report §2.8.2 chose Δh = 0.05 ft and
// Δγ = 1e-7 rad by such a study).
//
// One nominal at the default rtol (1e-11), then on its grid:
//   base:   centre, ±Δh, ±Δγ at the default steps (the table of `gtgen local`);
//   Δh:     for each Δh of the sweep, ±Δh re-solved; centre and ±Δγ from base;
//   Δγ:     for each Δγ, ±Δγ re-solved; centre and ±Δh from base;
//   rtol:   for each rtol, all five solves re-done at that rtol at the default
//           steps, on the same default nominal (so the grid is identical and the
//           exact gains can be compared across rtol), or with --own-nominal on a
//           nominal solved at that rtol.
// Every setting is reduced by core::ReduceToGainTable, so the agreement digits and the
// central quotients are exactly the tables'. Per setting and gain: median
// and minimum agreement digits of the one-sided quotients, median and maximum
// relative difference |central - exact| / |exact| and of the worse one-sided
// quotient, and the wall time of the setting's solves.
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client/commands.h"
#include "client/flags.h"
#include "core/aircraft.h"
#include "core/gain_table.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"

namespace gtgen::client {

namespace {

using Clock = std::chrono::steady_clock;

const std::vector<double> kDefaultDeltaHFt = {5.0, 0.5, 0.05, 5e-3, 5e-4, 5e-5};
const std::vector<double> kDefaultDeltaGammaRad = {1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9};
const std::vector<double> kDefaultRtol = {1e-7, 1e-9, 1e-11, 1e-12};

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// "5,0.5,0.05" of a list.
std::string ListText(const std::vector<double>& list) {
  std::ostringstream out;
  for (size_t i = 0; i < list.size(); ++i) out << (i ? "," : "") << list[i];
  return out.str();
}

struct AccuracyFlags {
  std::string aircraft;
  int grid = 12;
  int threads = 2;
  std::vector<double> delta_h_list = kDefaultDeltaHFt;
  std::vector<double> delta_gamma_list = kDefaultDeltaGammaRad;
  std::vector<double> rtol_list = kDefaultRtol;
  bool own_nominal = false;
  bool json = false;
};

// SolveNeighbor for every task on `threads` threads (each solve owns its
// solver, as in core::RunLocal). Sets *wall_s to the elapsed time.
std::vector<core::NeighborResult> SolveAll(const core::Aircraft& aircraft,
                                           const core::ProblemOptions& options,
                                           const core::NominalResult& nominal,
                                           const std::vector<core::NeighborTask>& tasks,
                                           int threads, double* wall_s) {
  const auto start = Clock::now();
  std::vector<core::NeighborResult> results(tasks.size());
  std::atomic<size_t> next{0};
  auto worker = [&]() {
    for (size_t i = next++; i < tasks.size(); i = next++) {
      results[i] = core::SolveNeighbor(aircraft, options, nominal, tasks[i]);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  *wall_s = Seconds(start, Clock::now());
  return results;
}

// The planned tasks whose perturbation is one of `which`.
std::vector<core::NeighborTask> TasksOf(const core::NominalResult& nominal,
                                        const std::vector<core::Perturbation>& which) {
  std::vector<core::NeighborTask> out;
  for (const core::NeighborTask& t : core::PlanNeighborTasks(nominal)) {
    if (std::find(which.begin(), which.end(), t.perturbation) != which.end()) out.push_back(t);
  }
  return out;
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double RelDiff(double a, double exact) {
  return std::abs(a - exact) / std::max(std::abs(exact), std::numeric_limits<double>::min());
}

// Statistics of one gain (h or gamma) over the grid of a reduced table.
// `results` are the neighbor results the table was reduced from (for the
// one-sided quotients); `delta` the step of this gain.
nlohmann::json GainStats(const core::GainTable& table,
                         const std::vector<core::NeighborResult>& results, bool h,
                         double delta) {
  const size_t n = table.points().size();
  std::vector<std::array<double, 5>> cl0(n);
  for (const core::NeighborResult& r : results) {
    cl0[r.task.grid_index][static_cast<int>(r.task.perturbation)] = r.cl0;
  }
  std::vector<double> digits, central, one_sided;
  for (const core::GridPoint& p : table.points()) {
    const double exact = h ? p.exact_dcl_dh_per_ft : p.exact_dcl_dgamma_per_rad;
    const double c = h ? p.dcl_dh_per_ft : p.dcl_dgamma_per_rad;
    const auto& q = cl0[p.index];
    const double plus = h ? q[1] : q[3], minus = h ? q[2] : q[4];
    const double q_plus = (plus - q[0]) / delta, q_minus = (q[0] - minus) / delta;
    digits.push_back(h ? p.agreement_digits_h : p.agreement_digits_gamma);
    central.push_back(RelDiff(c, exact));
    one_sided.push_back(std::max(RelDiff(q_plus, exact), RelDiff(q_minus, exact)));
  }
  return {{"agreement_digits_median", Median(digits)},
          {"agreement_digits_min", *std::min_element(digits.begin(), digits.end())},
          {"agreement_digits", digits},
          {"central_vs_exact_median", Median(central)},
          {"central_vs_exact_max", *std::max_element(central.begin(), central.end())},
          {"central_vs_exact", central},
          {"one_sided_vs_exact_median", Median(one_sided)},
          {"one_sided_vs_exact_max", *std::max_element(one_sided.begin(), one_sided.end())}};
}

// Reduces `results` into a table and summarizes one setting; a failed
// reduction (a solve that did not converge) is recorded, not fatal. The last
// `solves` entries of `results` are the solves made for this setting.
nlohmann::json Setting(const core::Aircraft& aircraft, const core::ProblemOptions& o,
                       const core::NominalResult& nominal,
                       const std::vector<core::NeighborResult>& results, double wall_s,
                       size_t solves, std::vector<core::GridPoint>* points) {
  // The solves of this setting are the last `solves` results.
  std::vector<double> iterations;
  for (size_t i = results.size() - std::min(solves, results.size()); i < results.size(); ++i) {
    iterations.push_back(results[i].report.iterations);
  }
  nlohmann::json s = {{"delta_h_ft", o.delta_h_ft},
                      {"delta_gamma_rad", o.delta_gamma_rad},
                      {"rtol", o.integration_rtol},
                      {"solves", solves},
                      {"iterations_median", Median(iterations)},
                      {"iterations_max",
                       iterations.empty() ? 0.0
                                          : *std::max_element(iterations.begin(), iterations.end())},
                      {"wall_s", wall_s}};
  auto table = core::ReduceToGainTable(aircraft, o, nominal, results);
  if (!table.ok()) {
    s["ok"] = false;
    s["error"] = std::string(table.status().message());
    return s;
  }
  s["ok"] = true;
  s["h"] = GainStats(*table, results, true, o.delta_h_ft);
  s["gamma"] = GainStats(*table, results, false, o.delta_gamma_rad);
  if (points != nullptr) *points = table->points();
  return s;
}

void PrintTable(const std::string& title, const nlohmann::json& rows, const char* key,
                const char* gain) {
  std::printf("\n%s\n", title.c_str());
  std::printf("%-16s %8s %8s %12s %12s %12s %7s %8s\n", key, "dig_med", "dig_min", "cen/ex_med",
              "cen/ex_max", "one/ex_med", "iters", "wall_s");
  for (const auto& r : rows) {
    if (!r["ok"].get<bool>()) {
      std::printf("%-16.3g failed: %s\n", r[key].get<double>(),
                  r["error"].get<std::string>().c_str());
      continue;
    }
    const auto& g = r[gain];
    std::printf("%-16.3g %8.2f %8.2f %12.3e %12.3e %12.3e %7.1f %8.2f\n", r[key].get<double>(),
                g["agreement_digits_median"].get<double>(), g["agreement_digits_min"].get<double>(),
                g["central_vs_exact_median"].get<double>(), g["central_vs_exact_max"].get<double>(),
                g["one_sided_vs_exact_median"].get<double>(),
                r["iterations_median"].get<double>(), r["wall_s"].get<double>());
  }
}

}  // namespace

int Accuracy(const AccuracyFlags& flags) {
  auto aircraft = core::Aircraft::Load(flags.aircraft);
  if (!aircraft.ok()) return Fail(aircraft.status());
  core::ProblemOptions base;
  base.grid_points = flags.grid;
  if (base.grid_points < 3) {
    return Fail(absl::InvalidArgumentError(
        absl::StrCat("--grid = ", base.grid_points, ": grid_points must be >= 3 for a table")));
  }
  const int* threads = &flags.threads;
  const std::vector<double>* dh_list = &flags.delta_h_list;
  const std::vector<double>* dg_list = &flags.delta_gamma_list;
  const std::vector<double>* rtol_list = &flags.rtol_list;
  // Validate every setting before any solve.
  for (double dh : *dh_list) {
    core::ProblemOptions o = base;
    o.delta_h_ft = dh;
    if (absl::Status st = core::ValidateOptions(o); !st.ok()) return Fail(st);
  }
  for (double dg : *dg_list) {
    core::ProblemOptions o = base;
    o.delta_gamma_rad = dg;
    if (absl::Status st = core::ValidateOptions(o); !st.ok()) return Fail(st);
  }
  for (double rtol : *rtol_list) {
    core::ProblemOptions o = base;
    o.integration_rtol = rtol;
    if (absl::Status st = core::ValidateOptions(o); !st.ok()) return Fail(st);
  }
  const bool own_nominal = flags.own_nominal;
  using P = core::Perturbation;
  const auto start = Clock::now();

  // The default nominal and the base setting.
  const auto t0 = Clock::now();
  auto nominal = core::SolveNominal(*aircraft, base, nullptr, *threads);
  if (!nominal.ok()) return Fail(nominal.status());
  const double nominal_s = Seconds(t0, Clock::now());
  double wall = 0.0;
  const auto all_tasks = core::PlanNeighborTasks(*nominal);
  const auto base_results = SolveAll(*aircraft, base, *nominal, all_tasks, *threads, &wall);
  nlohmann::json base_setting =
      Setting(*aircraft, base, *nominal, base_results, wall, all_tasks.size(), nullptr);
  if (!base_setting["ok"].get<bool>()) {
    return Fail(absl::InternalError(
        absl::StrCat("accuracy: default setting: ", base_setting["error"].get<std::string>())));
  }
  auto keep = [&](const std::vector<P>& which) {
    std::vector<core::NeighborResult> out;
    for (const auto& r : base_results) {
      if (std::find(which.begin(), which.end(), r.task.perturbation) != which.end()) {
        out.push_back(r);
      }
    }
    return out;
  };

  // Δh sweep at the default Δγ.
  nlohmann::json dh_rows = nlohmann::json::array();
  const auto h_tasks = TasksOf(*nominal, {P::kPlusH, P::kMinusH});
  for (double dh : *dh_list) {
    core::ProblemOptions o = base;
    o.delta_h_ft = dh;
    std::vector<core::NeighborResult> results = keep({P::kCenter, P::kPlusGamma, P::kMinusGamma});
    auto solved = SolveAll(*aircraft, o, *nominal, h_tasks, *threads, &wall);
    results.insert(results.end(), solved.begin(), solved.end());
    dh_rows.push_back(Setting(*aircraft, o, *nominal, results, wall, h_tasks.size(), nullptr));
  }

  // Δγ sweep at the default Δh.
  nlohmann::json dg_rows = nlohmann::json::array();
  const auto g_tasks = TasksOf(*nominal, {P::kPlusGamma, P::kMinusGamma});
  for (double dg : *dg_list) {
    core::ProblemOptions o = base;
    o.delta_gamma_rad = dg;
    std::vector<core::NeighborResult> results = keep({P::kCenter, P::kPlusH, P::kMinusH});
    auto solved = SolveAll(*aircraft, o, *nominal, g_tasks, *threads, &wall);
    results.insert(results.end(), solved.begin(), solved.end());
    dg_rows.push_back(Setting(*aircraft, o, *nominal, results, wall, g_tasks.size(), nullptr));
  }

  // rtol sweep at the default steps; the exact gains of every rtol are also
  // compared with those of the tightest rtol (same grid unless --own-nominal).
  nlohmann::json rtol_rows = nlohmann::json::array();
  std::vector<std::vector<core::GridPoint>> rtol_points(rtol_list->size());
  for (size_t i = 0; i < rtol_list->size(); ++i) {
    core::ProblemOptions o = base;
    o.integration_rtol = (*rtol_list)[i];
    const core::NominalResult* nom = &*nominal;
    absl::StatusOr<core::NominalResult> own;
    double own_nominal_s = 0.0;
    if (own_nominal) {
      const auto n0 = Clock::now();
      own = core::SolveNominal(*aircraft, o, nullptr, *threads);
      own_nominal_s = Seconds(n0, Clock::now());
      if (!own.ok()) {
        rtol_rows.push_back({{"rtol", o.integration_rtol},
                             {"ok", false},
                             {"error", absl::StrCat("nominal: ", own.status().message())}});
        continue;
      }
      nom = &*own;
    }
    const auto tasks = core::PlanNeighborTasks(*nom);
    auto results = SolveAll(*aircraft, o, *nom, tasks, *threads, &wall);
    nlohmann::json row =
        Setting(*aircraft, o, *nom, results, wall, tasks.size(), &rtol_points[i]);
    if (own_nominal) row["nominal_s"] = own_nominal_s;
    rtol_rows.push_back(row);
  }
  const size_t ref = static_cast<size_t>(
      std::min_element(rtol_list->begin(), rtol_list->end()) - rtol_list->begin());
  for (size_t i = 0; i < rtol_list->size(); ++i) {
    const auto& pts = rtol_points[i];
    const auto& rp = rtol_points[ref];
    if (pts.empty() || rp.size() != pts.size()) continue;
    std::vector<double> eh, eg;
    for (size_t k = 0; k < pts.size(); ++k) {
      eh.push_back(RelDiff(pts[k].exact_dcl_dh_per_ft, rp[k].exact_dcl_dh_per_ft));
      eg.push_back(RelDiff(pts[k].exact_dcl_dgamma_per_rad, rp[k].exact_dcl_dgamma_per_rad));
    }
    rtol_rows[i]["exact_vs_reference"] = {
        {"reference_rtol", (*rtol_list)[ref]},
        {"h_median", Median(eh)},
        {"h_max", *std::max_element(eh.begin(), eh.end())},
        {"gamma_median", Median(eg)},
        {"gamma_max", *std::max_element(eg.begin(), eg.end())}};
  }

  nlohmann::json energies = nlohmann::json::array();
  for (const auto& g : nominal->grid) energies.push_back(g.energy_to_go_ft);
  nlohmann::json out = {
      {"aircraft", aircraft->name()},
      {"grid_points", base.grid_points},
      {"energy_to_go_ft", energies},
      {"threads", *threads},
      {"rtol_sweep_nominal", own_nominal ? "own nominal per rtol" : "default nominal (rtol 1e-11)"},
      {"defaults", core::ToJson(base)},
      {"nominal_s", nominal_s},
      {"base", base_setting},
      {"delta_h_sweep", dh_rows},
      {"delta_gamma_sweep", dg_rows},
      {"rtol_sweep", rtol_rows},
      {"total_s", Seconds(start, Clock::now())}};
  if (flags.json) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::printf("%s, %d grid points, nominal %.1f s, total %.1f s, %d threads\n",
              aircraft->name().c_str(), base.grid_points, nominal_s,
              out["total_s"].get<double>(), *threads);
  std::printf("digits: agreement of the one-sided quotients; cen/ex, one/ex: relative difference "
              "of the central / worse one-sided quotient to the exact gain\n");
  PrintTable(absl::StrCat("dC_L/dh, delta_h sweep (delta_gamma ", base.delta_gamma_rad,
                          " rad, rtol ", base.integration_rtol, ")"),
             dh_rows, "delta_h_ft", "h");
  PrintTable(absl::StrCat("dC_L/dgamma, delta_gamma sweep (delta_h ", base.delta_h_ft,
                          " ft, rtol ", base.integration_rtol, ")"),
             dg_rows, "delta_gamma_rad", "gamma");
  PrintTable("dC_L/dh, rtol sweep (default steps)", rtol_rows, "rtol", "h");
  PrintTable("dC_L/dgamma, rtol sweep (default steps)", rtol_rows, "rtol", "gamma");
  for (const auto& r : rtol_rows) {
    if (!r.contains("exact_vs_reference")) continue;
    const auto& e = r["exact_vs_reference"];
    std::printf("rtol %-8.3g exact gains vs rtol %.3g: h median %.2e max %.2e, gamma median "
                "%.2e max %.2e\n",
                r["rtol"].get<double>(), e["reference_rtol"].get<double>(),
                e["h_median"].get<double>(), e["h_max"].get<double>(),
                e["gamma_median"].get<double>(), e["gamma_max"].get<double>());
  }
  return 0;
}

Command AccuracyCommand() {
  return {"accuracy", "the gains' accuracy against delta_h, delta_gamma and rtol (docs/accuracy.md)",
          [](CLI::App* app) -> CommandMain {
            auto f = std::make_shared<AccuracyFlags>();
            AddAircraftFlag(app, &f->aircraft);
            app->add_option("--grid", f->grid, "a fixed energy grid of N points (N >= 3)")
                ->type_name("N")->check(cli::Integer(-1000000000L, 1000000000L))
                ->capture_default_str();
            AddThreadsFlag(app, &f->threads, "threads of the solves");
            // A comma-separated list of numbers > 0 into *list.
            auto list = [&](const std::string& name, std::vector<double>* target,
                            const std::string& unit, const std::string& what) {
              app->add_option_function<std::string>(
                     name, [target](const std::string& text) { *target = cli::ParseList(text); },
                     what)
                  ->type_name(unit + ",...")->check(cli::PositiveList())
                  ->default_str(ListText(*target));
            };
            list("--delta-h-list", &f->delta_h_list, "FT", "the altitude perturbations swept [ft]");
            list("--delta-gamma-list", &f->delta_gamma_list, "RAD",
                 "the path-angle perturbations swept [rad]");
            list("--rtol-list", &f->rtol_list, "R", "the CVODES relative tolerances swept");
            app->add_flag("--own-nominal", f->own_nominal,
                          "solve the nominal again at each rtol (else the default rtol's nominal)")
                ->disable_flag_override();
            AddJsonFlag(app, &f->json, "print the study as JSON (else a text table)");
            return [f] { return Accuracy(*f); };
          }};
}

}  // namespace gtgen::client
