#include "core/simulate.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "core/closed_loop.h"
#include "core/envelope.h"
#include "core/nominal.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"
#include "core/shooting.h"

namespace gtgen::core {

namespace {

constexpr int kGuidedStates = 4;  // E, h, gamma, x

// Point-mass right-hand side under the guidance law; returns C_L too.
struct GuidedModel {
  const StateEulerSystem* sys;
  const GainTable* table;
  const Aircraft* aircraft;
  const SimulationOptions* options;

  double Law(const double* y) const {
    return options->guidance_cl ? options->guidance_cl(y[0], y[1], y[2])
                                : table->GuidanceCl(y[0], y[1], y[2]);
  }
  double Cl(const double* y) const {
    const FlightPoint<double> p = sys->Flight(y[0], y[1]);
    return std::clamp(Law(y), -p.cl_max, p.cl_max);
  }
  int Rhs(const double* y, double* ydot) const {
    if (!(y[0] - y[1] > 1.0) || !std::isfinite(y[0] + y[1] + y[2])) return 1;
    const FlightPoint<double> p = sys->Flight(y[0], y[1]);
    const double cl = std::clamp(Law(y), -p.cl_max, p.cl_max);
    const double w = aircraft->weight_lbf(), s = aircraft->wing_area_ft2();
    const double drag = p.qbar_psf * s * (p.cd0 + p.k * cl * cl);
    const double lift = p.qbar_psf * s * cl;
    const double v = p.speed_ft_s;
    ydot[0] = v * (p.thrust_lbf - drag) / w;
    ydot[1] = v * std::sin(y[2]);
    ydot[2] = kGravityFtPerS2 / v * (lift / w - std::cos(y[2]));
    ydot[3] = v * std::cos(y[2]);
    return 0;
  }
};

}  // namespace

absl::StatusOr<SimulationResult> SimulateClosedLoop(const Aircraft& aircraft,
                                                    const GainTable& table,
                                                    const SimulationOptions& options) {
  const nlohmann::json& meta = table.metadata();
  if (meta.value("variable_mass", false)) {
    return absl::FailedPreconditionError(
        "simulate: the table was generated with variable_mass; the closed-loop check flies the "
        "constant-weight model only (generate the table without --variable-mass)");
  }
  auto problem_options = ProblemOptionsFromJson(meta.at("options"));
  if (!problem_options.ok()) return problem_options.status();
  auto any_nominal = AnySolutionFromJson(meta.at("nominal").at("solution"), StateEulerSystem::kDim);
  if (!any_nominal.ok()) return any_nominal.status();
  const ShootingSolution nominal = ToFixedSolution<StateEulerSystem::kDim>(*any_nominal);
  const double tf = meta.at("final_time_s").get<double>();
  const double rtol = std::max(problem_options->integration_rtol, 1e-12);
  const double terrain = aircraft.limits().terrain_altitude_ft;
  StateEulerSystem sys(aircraft);
  ShootingOptions so;
  so.rtol = rtol;
  so.scale = ShootingScale(table.dash());
  auto solver_or = ShootingSolver::Create(sys, so);
  if (!solver_or.ok()) return solver_or.status();
  ShootingSolver& solver = **solver_or;

  // Start point: a grid energy (the lowest flyable one unless given).
  const GridPoint* start = nullptr;
  auto flyable = [&](const GridPoint& g) {
    const double h = g.h_ft + options.altitude_offset_ft;
    if (h < terrain || g.energy_ft - h <= 0.0) return false;
    const double v = std::sqrt(2.0 * kGravityFtPerS2 * (g.energy_ft - h));
    return v >= options.min_speed_over_stall * StallSpeedFtS(aircraft, h);
  };
  for (const GridPoint& g : table.points()) {
    if (options.energy_ft > 0.0) {
      if (std::abs(g.energy_ft - options.energy_ft) <= 1e-6 * options.energy_ft ||
          (start == nullptr && g.energy_ft >= options.energy_ft)) {
        start = &g;
        break;
      }
    } else if (flyable(g)) {
      start = &g;
      break;
    }
  }
  if (start == nullptr || !flyable(*start)) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "no grid energy%s where the state disturbed by %.1f ft is flyable (above the terrain, "
        "V >= %.2f x stall)",
        options.energy_ft > 0.0 ? absl::StrFormat(" at or above %.1f ft", options.energy_ft) : "",
        options.altitude_offset_ft, options.min_speed_over_stall));
  }
  SimulationResult out;
  out.start_time_s = start->time_s;
  out.remaining_time_s = tf - start->time_s;
  auto y_star = solver.StateAt(nominal, start->time_s);
  if (!y_star.ok()) return y_star.status();
  const Eigen::Vector3d x_star = y_star->head<3>();
  const Eigen::Vector3d dx(0.0, options.altitude_offset_ft, options.gamma_offset_rad);
  out.start_energy_ft = x_star[0];
  out.start_h_ft = x_star[1] + dx[1];
  out.start_gamma_rad = x_star[2] + dx[2];

  // Guided flight.
  GuidedModel model{&sys, &table, &aircraft, &options};
  auto rhs = [&model](double, const double* y, double* ydot) { return model.Rhs(y, ydot); };
  auto jac = [&model](double, const double* y, double* j) -> int {
    return CentralDifferenceJacobian<kGuidedStates>(
        [&model](const double* x, double* f) { return model.Rhs(x, f); },
        std::array<double, kGuidedStates>{1e-3, 1e-3, 1e-7, 1e-3}, y, j);
  };
  IntegratorOptions io;
  io.rtol = rtol;
  io.atol = {rtol * so.scale[0], rtol * so.scale[1], rtol, rtol * 1e5};
  auto integ = OdeIntegrator::Create(kGuidedStates, rhs, jac, io);
  if (!integ.ok()) return integ.status();
  Eigen::VectorXd yg(4), yg1;
  yg << out.start_energy_ft, out.start_h_ft, out.start_gamma_rad, 0.0;
  const int n_samples =
      std::max(2, static_cast<int>(std::ceil(out.remaining_time_s / options.sample_interval_s)));
  double t = 0.0;
  out.guided.push_back({0.0, yg[0], yg[1], yg[2], 0.0, model.Cl(yg.data())});
  for (int k = 1; k <= n_samples; ++k) {
    const double t1 = out.remaining_time_s * k / n_samples;
    absl::Status st = (*integ)->Integrate(t, yg, t1, &yg1);
    if (!st.ok()) {
      return absl::InternalError(
          absl::StrFormat("guided flight from h = %.1f ft: %s", out.start_h_ft, st.message()));
    }
    yg = yg1;
    t = t1;
    out.guided.push_back({t, yg[0], yg[1], yg[2], yg[3], model.Cl(yg.data())});
  }
  out.guided_range_ft = yg[3];
  out.guided_final_energy_to_go_ft = table.dash().energy_ft - yg[0];
  out.guided_final_h_ft = yg[1];
  out.guided_final_gamma_rad = yg[2];

  // Optimal from the same state: homotopy in the disturbance from the nominal tail.
  ShootingSolution sol;
  sol.node_times_s.push_back(0.0);
  sol.nodes.push_back(*y_star);
  for (size_t j = 1; j + 1 < nominal.node_times_s.size(); ++j) {
    const double tj = nominal.node_times_s[j];
    if (tj - start->time_s < 0.25 || tf - tj < 0.25) continue;
    sol.node_times_s.push_back(tj - start->time_s);
    sol.nodes.push_back(nominal.nodes[j]);
  }
  sol.node_times_s.push_back(out.remaining_time_s);
  ShootingProblem bvp;
  bvp.xf = Eigen::Vector3d(table.dash().energy_ft, table.dash().altitude_ft, 0.0);
  double s = 0.0, ds = 0.1;
  SolveReport r;
  while (s < 1.0) {
    if (ds < 1e-5) {
      return absl::InternalError(absl::StrFormat(
          "optimal solution from h = %.1f ft, gamma = %.5f rad: homotopy stalled at %.5f of the "
          "disturbance: %s after %d iterations, residual %.3e (worst node %d): %s",
          out.start_h_ft, out.start_gamma_rad, s, TerminationName(r.termination), r.iterations,
          r.residual_norm, r.worst_node, r.message));
    }
    const double s_new = std::min(1.0, s + ds);
    bvp.x0 = x_star + s_new * dx;
    ShootingSolution guess = sol;
    r = solver.Solve(bvp, &guess);
    if (!r.converged()) {
      ds *= 0.5;
      continue;
    }
    sol = std::move(guess);
    s = s_new;
    ++out.homotopy_steps;
    if (r.iterations <= 4) ds = std::min(2.0 * ds, 1.0);
  }
  // Optimal range and samples.
  double range = 0.0;
  for (int k = 0; k <= n_samples; ++k) {
    const double tk = out.remaining_time_s * k / n_samples;
    auto y = solver.StateAt(sol, tk);
    if (!y.ok()) return y.status();
    out.optimal.push_back({tk, (*y)[0], (*y)[1], (*y)[2], 0.0, sys.Cl(*y)});
  }
  auto range_or = RangeAlong(sys, sol, bvp.x0, rtol, so.scale);
  if (!range_or.ok()) return range_or.status();
  range = *range_or;
  out.optimal_range_ft = range;
  for (size_t k = 0; k < out.optimal.size(); ++k) {
    out.optimal[k].range_ft = (k + 1 == out.optimal.size()) ? range : 0.0;
  }
  out.range_deficit_ft = out.optimal_range_ft - out.guided_range_ft;
  for (const SimulationSample& o : out.optimal) {
    out.max_altitude_difference_ft =
        std::max(out.max_altitude_difference_ft, std::abs(o.h_ft - AltitudeAt(out.guided, o.time_s)));
  }
  return out;
}

}  // namespace gtgen::core
