#include "core/simulate_turning.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "core/closed_loop.h"
#include "core/heading_lattice.h"
#include "core/integrator.h"
#include "core/nominal.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/shooting.h"
#include "core/turning_dynamics.h"

namespace gtgen::core {

namespace {

constexpr int kGuidedStates = 6;  // E, h, gamma, chi, x, y
// Homotopy in the disturbance for the optimal path: first step, growth after
// a solve within kEasyIterations, smallest step.
constexpr double kFirstHomotopyStep = 0.1;
constexpr double kHomotopyGrowth = 2.0;
constexpr double kMinHomotopyStep = 1e-5;
constexpr int kEasyIterations = 4;
// The nominal's nodes closer than this to the start or the end are dropped
// from the warm start [s] (as for the symmetric check).
constexpr double kMinArcS = 0.25;

struct GuidedTurn {
  const TurningSystem* sys;
  const GainLattice* lattice;
  double dash_energy_ft;

  // The bounded guidance lift at y = (E, h, gamma, chi, ...).
  std::array<double, 2> Lift(const double* y) const {
    std::array<double, 2> u =
        lattice->GuidanceLift(dash_energy_ft, y[0], y[1], y[2], -y[3]);
    const FlightPoint<double> p = sys->symmetric().Flight(y[0], y[1]);
    const double bound = sys->LiftBound(p);
    const double size = std::hypot(u[0], u[1]);
    if (size > bound) {
      u[0] *= bound / size;
      u[1] *= bound / size;
    }
    return u;
  }
  int Rhs(const double* y, double* ydot) const {
    if (!(y[0] - y[1] > 1.0) || !std::isfinite(y[0] + y[1] + y[2] + y[3]) ||
        !(std::cos(y[2]) > kMinCosPathAngle)) {
      return 1;
    }
    const FlightPoint<double> p = sys->symmetric().Flight(y[0], y[1]);
    const std::array<double, 2> u = Lift(y);
    const Aircraft& ac = sys->aircraft();
    const double w = ac.weight_lbf(), q_ratio = p.qbar_psf * ac.wing_area_ft2() / w;
    const double v = p.speed_ft_s, cg = std::cos(y[2]);
    const double drag = p.qbar_psf * ac.wing_area_ft2() * (p.cd0 + p.k * (u[0] * u[0] + u[1] * u[1]));
    ydot[0] = v * (p.thrust_lbf - drag) / w;
    ydot[1] = v * std::sin(y[2]);
    ydot[2] = kGravityFtPerS2 / v * (q_ratio * u[0] - cg);
    ydot[3] = kGravityFtPerS2 * q_ratio * u[1] / (v * cg);
    ydot[4] = v * cg * std::cos(y[3]);
    ydot[5] = v * cg * std::sin(y[3]);
    return 0;
  }
};

}  // namespace

absl::StatusOr<TurningSimulationResult> SimulateTurningClosedLoop(
    const Aircraft& aircraft, const GainTable& table, const TurningSimulationOptions& options) {
  const GainLattice* lattice = table.lattice();
  if (lattice == nullptr) {
    return absl::FailedPreconditionError(
        "simulate --heading-offset-deg: the table has no heading-to-go lattice (generate it with "
        "--heading-to-go-deg, e.g. 0,15,30,45,60,75,90)");
  }
  const nlohmann::json& meta = table.metadata();
  auto problem_options = ProblemOptionsFromJson(meta.at("options"));
  if (!problem_options.ok()) return problem_options.status();
  auto any_nominal = AnySolutionFromJson(meta.at("nominal").at("solution"), StateEulerSystem::kDim);
  if (!any_nominal.ok()) return any_nominal.status();
  const ShootingSolution nominal = ToFixedSolution<StateEulerSystem::kDim>(*any_nominal);
  const double tf = meta.at("final_time_s").get<double>();
  const double rtol = std::max(problem_options->integration_rtol, 1e-12);
  const double terrain = aircraft.limits().terrain_altitude_ft;
  const SimulationOptions& base = options.base;
  const TurningSystem sys(aircraft);
  ShootingSolverT<TurningSystem>::Options so;
  so.rtol = rtol;
  so.scale = LatticeScale(table.dash());
  auto solver_or = ShootingSolverT<TurningSystem>::Create(sys, so);
  if (!solver_or.ok()) return solver_or.status();
  auto& solver = **solver_or;
  StateEulerSystem sym(aircraft);
  ShootingOptions sym_options;
  sym_options.rtol = rtol;
  sym_options.scale = ShootingScale(table.dash());
  auto sym_solver = ShootingSolver::Create(sym, sym_options);
  if (!sym_solver.ok()) return sym_solver.status();

  // Start: a grid energy whose disturbed state is flyable and whose heading
  // is inside the lattice.
  const double psi0 = options.heading_offset_deg;
  const GridPoint* start = nullptr;
  auto flyable = [&](const GridPoint& g) {
    const double h = g.h_ft + base.altitude_offset_ft;
    if (h < terrain || g.energy_ft - h <= 0.0) return false;
    if (std::abs(psi0) > lattice->CoveredHeadingDeg(g.energy_to_go_ft)) return false;
    const double v = std::sqrt(2.0 * kGravityFtPerS2 * (g.energy_ft - h));
    return v >= base.min_speed_over_stall * StallSpeedFtS(aircraft, h);
  };
  for (const GridPoint& g : table.points()) {
    if (base.energy_ft > 0.0 && g.energy_ft < base.energy_ft * (1.0 - 1e-9)) continue;
    if (flyable(g)) {
      start = &g;
      break;
    }
  }
  if (start == nullptr) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "no grid energy where the state disturbed by %.1f ft and heading-to-go %.4g deg is "
        "flyable (above the terrain, V >= %.2f x stall) and inside the lattice",
        base.altitude_offset_ft, psi0, base.min_speed_over_stall));
  }
  TurningSimulationResult out;
  out.start_time_s = start->time_s;
  out.remaining_time_s = tf - start->time_s;
  auto y_star = (*sym_solver)->StateAt(nominal, start->time_s);
  if (!y_star.ok()) return y_star.status();
  const Eigen::Vector4d x_star((*y_star)[0], (*y_star)[1], (*y_star)[2], 0.0);
  const Eigen::Vector4d dx(0.0, base.altitude_offset_ft, base.gamma_offset_rad,
                           -psi0 * kRadPerDeg);
  out.start_energy_ft = x_star[0];
  out.start_h_ft = x_star[1] + dx[1];
  out.start_gamma_rad = x_star[2] + dx[2];
  out.start_heading_to_go_deg = psi0;

  // Guided flight.
  GuidedTurn model{&sys, lattice, table.dash().energy_ft};
  auto rhs = [&model](double, const double* y, double* ydot) { return model.Rhs(y, ydot); };
  auto jac = [&model](double, const double* y, double* j) -> int {
    return CentralDifferenceJacobian<kGuidedStates>(
        [&model](const double* x, double* f) { return model.Rhs(x, f); },
        std::array<double, kGuidedStates>{1e-3, 1e-3, 1e-7, 1e-7, 1e-3, 1e-3}, y, j);
  };
  IntegratorOptions io;
  io.rtol = rtol;
  io.atol = {rtol * so.scale[0], rtol * so.scale[1], rtol, rtol, rtol * 1e5, rtol * 1e5};
  auto integ = OdeIntegrator::Create(kGuidedStates, rhs, jac, io);
  if (!integ.ok()) return integ.status();
  Eigen::VectorXd yg(kGuidedStates), yg1;
  yg << out.start_energy_ft, out.start_h_ft, out.start_gamma_rad, dx[3], 0.0, 0.0;
  auto sample = [&](double t, const Eigen::VectorXd& y) {
    const std::array<double, 2> u = model.Lift(y.data());
    return TurningSimulationSample{t, y[0], y[1], y[2], -y[3] * kDegPerRad, y[4], y[5],
                         std::hypot(u[0], u[1]), std::atan2(u[1], u[0])};
  };
  const int n_samples =
      std::max(2, static_cast<int>(std::ceil(out.remaining_time_s / base.sample_interval_s)));
  double t = 0.0;
  out.guided.push_back(sample(0.0, yg));
  for (int k = 1; k <= n_samples; ++k) {
    const double t1 = out.remaining_time_s * k / n_samples;
    if (absl::Status st = (*integ)->Integrate(t, yg, t1, &yg1); !st.ok()) {
      return absl::InternalError(absl::StrFormat(
          "guided flight from h = %.1f ft, heading-to-go %.4g deg: %s", out.start_h_ft, psi0,
          st.message()));
    }
    yg = yg1;
    t = t1;
    out.guided.push_back(sample(t, yg));
  }
  out.guided_range_ft = yg[4];
  out.guided_cross_range_ft = yg[5];
  out.guided_final_heading_to_go_deg = -yg[3] * kDegPerRad;
  out.guided_final_energy_to_go_ft = table.dash().energy_ft - yg[0];

  // Optimal from the same state: homotopy in the disturbance from the
  // nominal's tail, embedded.
  ShootingSolverT<TurningSystem>::Solution sol;
  sol.node_times_s.push_back(0.0);
  sol.nodes.push_back(TurningSystem::Embed(*y_star));
  for (size_t j = 1; j + 1 < nominal.node_times_s.size(); ++j) {
    const double tj = nominal.node_times_s[j];
    if (tj - start->time_s < kMinArcS || tf - tj < kMinArcS) continue;
    sol.node_times_s.push_back(tj - start->time_s);
    sol.nodes.push_back(TurningSystem::Embed(nominal.nodes[j]));
  }
  sol.node_times_s.push_back(out.remaining_time_s);
  ShootingProblemT<4> bvp;
  bvp.xf = Eigen::Vector4d(table.dash().energy_ft, table.dash().altitude_ft, 0.0, 0.0);
  double s = 0.0, ds = kFirstHomotopyStep;
  SolveReport r;
  while (s < 1.0) {
    if (ds < kMinHomotopyStep) {
      return absl::InternalError(absl::StrFormat(
          "optimal 3-D path from h = %.1f ft, gamma = %.5f rad, heading-to-go %.4g deg: homotopy "
          "stalled at %.5f of the disturbance: %s", out.start_h_ft, out.start_gamma_rad, psi0, s,
          DescribeSolve(r)));
    }
    const double s_new = std::min(1.0, s + ds);
    bvp.x0 = x_star + s_new * dx;
    auto guess = sol;
    r = solver.Solve(bvp, &guess);
    if (!r.converged()) {
      ds *= 0.5;
      continue;
    }
    sol = std::move(guess);
    s = s_new;
    ++out.homotopy_steps;
    if (r.iterations <= kEasyIterations) ds = std::min(kHomotopyGrowth * ds, 1.0);
  }
  // Its ground track, arc by arc, and samples.
  double x = 0.0, y = 0.0;
  for (int j = 0; j < sol.arcs(); ++j) {
    Vec8 start_y = sol.nodes[j];
    if (j == 0) start_y.head<4>() = bvp.x0;
    auto end = IntegrateWithGroundTrack(sys, sol.node_times_s[j], start_y,
                                        sol.node_times_s[j + 1], rtol, so.scale);
    if (!end.ok()) return end.status();
    x += end->x_ft;
    y += end->y_ft;
  }
  out.optimal_range_ft = x;
  out.optimal_cross_range_ft = y;
  for (int k = 0; k <= n_samples; ++k) {
    const double tk = out.remaining_time_s * k / n_samples;
    auto yk = solver.StateAt(sol, tk);
    if (!yk.ok()) return yk.status();
    const Eigen::Vector2d u = sys.Lift(*yk);
    out.optimal.push_back({tk, (*yk)[0], (*yk)[1], (*yk)[2], -(*yk)[3] * kDegPerRad, 0.0, 0.0,
                           u.norm(), std::atan2(u[1], u[0])});
  }
  out.optimal.back().x_ft = x;
  out.optimal.back().y_ft = y;
  out.range_deficit_ft = out.optimal_range_ft - out.guided_range_ft;
  out.range_deficit_fraction = out.range_deficit_ft / out.optimal_range_ft;
  for (const TurningSimulationSample& o : out.optimal) {
    out.max_altitude_difference_ft = std::max(out.max_altitude_difference_ft,
                                              std::abs(o.h_ft - AltitudeAt(out.guided, o.time_s)));
  }
  return out;
}

}  // namespace gtgen::core
