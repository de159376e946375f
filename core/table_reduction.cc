#include "core/table_reduction.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "core/neighbor_solve.h"
#include "core/result_json.h"

namespace gtgen::core {

namespace {

constexpr double kMaxAgreementDigits = 16.0;

double Digits(double a, double b) {
  const double ref = std::max(std::abs(a), std::abs(b));
  const double diff = std::abs(a - b);
  if (ref == 0.0) return 0.0;
  if (diff == 0.0) return kMaxAgreementDigits;
  return std::clamp(-std::log10(diff / ref), 0.0, kMaxAgreementDigits);
}

double Median(std::vector<int> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

absl::StatusOr<GainTable> ReduceToGainTable(const Aircraft& aircraft, const ProblemOptions& options,
                                 const NominalResult& nominal,
                                 const std::vector<NeighborResult>& results) {
  const int n = static_cast<int>(nominal.grid.size());
  std::vector<std::array<const NeighborResult*, 5>> by_point(n);
  for (auto& a : by_point) a.fill(nullptr);
  std::vector<int> iterations = nominal.statistics.newton_iterations;
  double wall = nominal.statistics.wall_s;
  for (const NeighborResult& r : results) {
    const int k = r.task.grid_index;
    const int p = static_cast<int>(r.task.perturbation);
    if (k < 0 || k >= n || p < 0 || p > 4) {
      return absl::InvalidArgumentError(
          absl::StrFormat("task result for grid point %d, perturbation %d is outside the plan", k, p));
    }
    by_point[k][p] = &r;
    iterations.push_back(r.report.iterations);
    wall += NeighborWallSeconds(r);
  }
  std::vector<GridPoint> points;
  for (int k = 0; k < n; ++k) {
    for (int p = 0; p < 5; ++p) {
      const NeighborResult* r = by_point[k][p];
      if (r == nullptr) {
        return absl::FailedPreconditionError(absl::StrFormat(
            "grid point %d, %s: no result", k, PerturbationName(static_cast<Perturbation>(p))));
      }
      if (!r->report.converged()) {
        // Results without attempts (older workers, setup failures) made one.
        std::string strategies;
        for (const NeighborAttempt& a : r->attempts) {
          strategies += (strategies.empty() ? "" : ", ") + a.strategy;
        }
        const int attempts = std::max<int>(1, r->attempts.size());
        const std::string last =
            r->attempts.empty() ? std::string() : " (" + r->attempts.back().strategy + ")";
        return absl::FailedPreconditionError(absl::StrFormat(
            "grid point %d (energy-to-go %.6g ft), %s: not converged after %d attempt%s%s; "
            "last attempt%s: %s after %d iterations, residual %.3e, worst node %d: %s",
            k, nominal.grid[k].energy_to_go_ft, PerturbationName(static_cast<Perturbation>(p)),
            attempts, attempts == 1 ? "" : "s", strategies.empty() ? "" : " (" + strategies + ")",
            last, TerminationName(r->report.termination), r->report.iterations,
            r->report.residual_norm, r->report.worst_node, r->report.message));
      }
    }
    GridPoint g = nominal.grid[k];
    const double c0 = by_point[k][0]->cl0;
    const double ph = by_point[k][1]->cl0, mh = by_point[k][2]->cl0;
    const double pg = by_point[k][3]->cl0, mg = by_point[k][4]->cl0;
    g.cl = c0;
    g.dcl_dh_per_ft = (ph - mh) / (2.0 * options.delta_h_ft);
    g.dcl_dgamma_per_rad = (pg - mg) / (2.0 * options.delta_gamma_rad);
    g.agreement_digits_h = Digits((ph - c0) / options.delta_h_ft, (c0 - mh) / options.delta_h_ft);
    g.agreement_digits_gamma =
        Digits((pg - c0) / options.delta_gamma_rad, (c0 - mg) / options.delta_gamma_rad);
    g.exact_dcl_dh_per_ft = by_point[k][0]->exact_dcl_dh_per_ft;
    g.exact_dcl_dgamma_per_rad = by_point[k][0]->exact_dcl_dgamma_per_rad;
    points.push_back(g);
  }
  nlohmann::json meta;
  meta["aircraft"] = {{"name", aircraft.name()},
                      {"json", aircraft.document().json},
                      {"files", aircraft.document().files}};
  meta["options"] = ToJson(options);
  meta["liftoff_energy_ft"] = nominal.liftoff_energy_ft;
  meta["final_time_s"] = nominal.final_time_s;
  meta["final_load_factor"] = nominal.final_load_factor;
  meta["range_ft"] = nominal.range_ft;
  meta["hamiltonian_drift"] = nominal.hamiltonian_drift;
  meta["table_end"] = {{"energy_to_go_ft", nominal.table_end_energy_to_go_ft},
                       {"reason", nominal.table_end_reason}};
  // The grid rule, the splines' variable and the interpolation error of these
  // splines at the check points.
  {
    auto grid_record = RecordForTable(nominal.energy_grid, points);
    if (!grid_record.ok()) return grid_record.status();
    meta["energy_grid"] = *grid_record;
  }
  meta["system"] = SystemName(nominal.system);
  meta["variable_mass"] = nominal.variable_mass();
  meta["initial_weight_lbf"] = nominal.initial_weight_lbf;
  meta["final_weight_lbf"] = nominal.final_weight_lbf;
  if (nominal.variable_mass()) {
    // The nominal's weight at each gain point (the weight the gains are for).
    std::vector<double> w;
    for (const Eigen::VectorXd& y : nominal.grid_states) w.push_back(y[kMassWeight]);
    meta["gain_point_weight_lbf"] = w;
    // The exact weight gain at each gain point (implicit-function theorem on
    // the centre task, like exact_dcl_dh_per_ft): for a weight off the
    // nominal's, dC_L = dC_L/dW (W - W*).
    std::vector<double> gw;
    for (int k = 0; k < n; ++k) gw.push_back(by_point[k][0]->exact_dcl_dw_per_lbf);
    meta["gain_point_exact_dcl_dw_per_lbf"] = gw;
  }
  meta["nominal"] = {{"solution", ToJson(nominal.solution)},
                     {"solves", nominal.statistics.solves},
                     {"wall_s", nominal.statistics.wall_s},
                     {"reused_from", nominal.reused_from}};
  meta["solves"] = {{"count", static_cast<int>(iterations.size())},
                    {"newton_iterations_median", Median(iterations)},
                    {"wall_s", wall},
                    {"neighbor_tasks", static_cast<int>(results.size())}};
  return GainTable::Create(nominal.dash, std::move(points), std::move(meta));
}

}  // namespace gtgen::core
