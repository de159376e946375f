#include "core/mass_nominal.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include "absl/strings/str_format.h"

namespace gtgen::core {

namespace {

constexpr double kLoadFactorTol = 1e-7;       // |n(0) - 1| at the lift-off energy (as nominal.cc)
constexpr double kMinFuelFlowStep = 1.0 / 256.0;
constexpr int kFastSolveIterations = 4;
constexpr double kStepGrowth = 1.5;

}  // namespace

Vec8 MassShootingScale(const DashPoint& dash, double initial_weight_lbf) {
  const Vec6 c = ShootingScale(dash);
  Vec8 s;
  s << c[kEnergy], c[kAltitude], c[kPathAngle], initial_weight_lbf, c[kLambdaE], c[kLambdaH],
      c[kLambdaGamma], std::abs(dash.lambda_e) * std::max(dash.energy_ft, 1e4) / initial_weight_lbf;
  return s;
}

absl::StatusOr<MassNominalPath> ComputeVariableMassNominal(const Aircraft& aircraft,
                                                          const NominalPath& constant_weight,
                                                          double rtol, int threads) {
  if (!(aircraft.specific_impulse_s() > 0.0)) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "variable_mass: aircraft '%s' has no specific_impulse_s (needed for dW/dt = -T/Isp)",
        aircraft.name()));
  }
  const auto start = std::chrono::steady_clock::now();
  const double w0 = aircraft.weight_lbf();
  const DashPoint& dash = constant_weight.dash;
  MassNominalPath path;
  ShootingOptions8 so;
  so.rtol = rtol;
  so.scale = MassShootingScale(dash, w0);
  so.threads = threads;

  ShootingProblem8 problem;
  problem.x0 << constant_weight.problem.x0, w0;
  problem.xf << constant_weight.problem.xf, 0.0;
  ShootingSolution8 solution;
  solution.node_times_s = constant_weight.solution.node_times_s;
  for (const Vec6& y : constant_weight.solution.nodes) {
    solution.nodes.push_back(VariableMassSystem::WithWeight(y, w0, 0.0));
  }
  auto solve = [&](const VariableMassSystem& sys, const ShootingProblem8& p,
                   ShootingSolution8* s) -> absl::StatusOr<SolveReport> {
    auto solver = MassShootingSolver::Create(sys, so);
    if (!solver.ok()) return solver.status();
    SolveReport r = (*solver)->Solve(p, s);
    path.statistics.solves += 1;
    path.statistics.newton_iterations.push_back(r.iterations);
    return r;
  };

  // 1. Constant weight (phi = 0): lambda_W follows.
  {
    VariableMassSystem sys(aircraft, 0.0);
    auto r = solve(sys, problem, &solution);
    if (!r.ok()) return r.status();
    if (!r->converged()) {
      return absl::InternalError(absl::StrFormat(
          "variable-mass nominal, step 1 (constant weight, lambda_W): %s", DescribeSolve(*r)));
    }
    path.log.push_back(absl::StrFormat("fuel flow 0: %d iterations, lambda_W(0) = %.6g ft/lbf",
                                       r->iterations, solution.nodes[0][kMassLambdaW]));
    path.report = *r;
  }
  // 2. Continuation in the fuel-flow factor.
  double phi = 0.0, step = kFirstFuelFlowStep;
  SolveReport last_failure;
  while (phi < 1.0) {
    if (step < kMinFuelFlowStep) {
      return absl::InternalError(absl::StrFormat(
          "variable-mass nominal, step 2: fuel-flow continuation stalled at factor %.5f (step "
          "%.5f < %.5f): %s",
          phi, step, kMinFuelFlowStep, DescribeSolve(last_failure)));
    }
    const double target = std::min(1.0, phi + step);
    VariableMassSystem sys(aircraft, target);
    ShootingSolution8 trial = solution;
    auto r = solve(sys, problem, &trial);
    if (!r.ok()) return r.status();
    if (!r->converged()) {
      last_failure = *r;
      path.log.push_back(
          absl::StrFormat("fuel flow %.5f rejected: %s", target, DescribeSolve(*r)));
      step *= 0.5;
      continue;
    }
    phi = target;
    solution = std::move(trial);
    path.report = *r;
    path.log.push_back(absl::StrFormat("fuel flow %.5f: %d iterations, W(t_f) = %.2f lbf", phi,
                                       r->iterations, solution.nodes.back()[kMassWeight]));
    if (r->iterations <= kFastSolveIterations) step *= kStepGrowth;
  }
  VariableMassSystem sys(aircraft, 1.0);
  auto solver_or = MassShootingSolver::Create(sys, so);
  if (!solver_or.ok()) return solver_or.status();
  MassShootingSolver& solver = **solver_or;
  // 3. The terminal point at the dash point of the arriving aircraft.
  path.dash = dash;
  for (int round = 0;; ++round) {
    auto yf = solver.FinalState(solution);
    if (!yf.ok()) return yf.status();
    const double w_arrival = (*yf)[kMassWeight];
    if (round > 0 && std::abs(w_arrival - path.dash_weight_lbf) < kArrivalWeightTolLbf) break;
    if (round >= 8) {
      return absl::InternalError(absl::StrFormat(
          "variable-mass nominal, step 3: the arrival weight did not settle in 8 rounds "
          "(W(t_f) = %.3f lbf, dash point for %.3f lbf)",
          w_arrival, path.dash_weight_lbf));
    }
    auto arrival_dash = FindDashPoint(aircraft.WithWeight(w_arrival));
    if (!arrival_dash.ok()) {
      return absl::Status(
          arrival_dash.status().code(),
          absl::StrFormat("variable-mass nominal, step 3: dash point at %.1f lbf: %s", w_arrival,
                          arrival_dash.status().message()));
    }
    const Eigen::Vector4d from = problem.xf;
    const Eigen::Vector4d to(arrival_dash->energy_ft, arrival_dash->altitude_ft, 0.0, 0.0);
    double s = 0.0, ds = 1.0;
    while (s < 1.0) {
      if (ds < kMinFuelFlowStep) {
        return absl::InternalError(absl::StrFormat(
            "variable-mass nominal, step 3: terminal-point continuation to the dash point at "
            "%.1f lbf stalled at %.5f: %s",
            w_arrival, s, DescribeSolve(last_failure)));
      }
      const double target = std::min(1.0, s + ds);
      ShootingProblem8 trial_problem = problem;
      trial_problem.xf = from + target * (to - from);
      ShootingSolution8 trial = solution;
      const SolveReport r = solver.Solve(trial_problem, &trial);
      path.statistics.solves += 1;
      path.statistics.newton_iterations.push_back(r.iterations);
      if (!r.converged()) {
        last_failure = r;
        ds *= 0.5;
        continue;
      }
      s = target;
      problem = trial_problem;
      solution = std::move(trial);
      path.report = r;
    }
    path.dash = *arrival_dash;
    path.dash_weight_lbf = w_arrival;
    path.log.push_back(absl::StrFormat(
        "arrival dash point for %.2f lbf: E = %.3f ft, h = %.3f ft, M = %.4f", w_arrival,
        arrival_dash->energy_ft, arrival_dash->altitude_ft, arrival_dash->mach));
  }
  // 4. Lift-off energy: n(0) = 1 along (E, terrain, 0, W_0), secant in E_0.
  auto n0_of = [&](const ShootingProblem8& p, const ShootingSolution8& s) {
    Vec8 y = s.nodes[0];
    y.head<4>() = p.x0;
    return sys.LoadFactor(y);
  };
  auto move_to_energy = [&](double e_new, ShootingProblem8* p,
                            ShootingSolution8* s) -> absl::Status {
    ShootingProblem8 trial = *p;
    trial.x0[kMassEnergy] = e_new;
    ShootingSolution8 guess = *s;
    const SolveReport r = solver.Solve(trial, &guess);
    path.statistics.solves += 1;
    path.statistics.newton_iterations.push_back(r.iterations);
    if (!r.converged()) {
      return absl::InternalError(absl::StrFormat(
          "variable-mass nominal, step 4 (lift-off energy) at E0 = %.4f ft: %s", e_new,
          DescribeSolve(r)));
    }
    *p = trial;
    *s = std::move(guess);
    path.report = r;
    return absl::OkStatus();
  };
  for (int k = 0; k < 30; ++k) {
    const double n0 = n0_of(problem, solution) - 1.0;
    if (std::abs(n0) <= kLoadFactorTol) break;
    const double e0 = problem.x0[kMassEnergy];
    ShootingProblem8 p2 = problem;
    ShootingSolution8 s2 = solution;
    if (absl::Status st = move_to_energy(e0 - 1.0, &p2, &s2); !st.ok()) return st;
    const double slope = n0 - (n0_of(p2, s2) - 1.0);  // per ft
    const double e_new = e0 - n0 / slope;
    if (absl::Status st = move_to_energy(e_new, &problem, &solution); !st.ok()) return st;
    path.log.push_back(absl::StrFormat("lift-off: E0 = %.4f ft, n(0) - 1 = %.3e", e_new,
                                       n0_of(problem, solution) - 1.0));
  }
  const double n0 = n0_of(problem, solution);
  if (!(std::abs(n0 - 1.0) <= kLoadFactorTol)) {
    return absl::InternalError(absl::StrFormat(
        "variable-mass nominal, step 4: n(0) = %.9f after 30 secant steps (E0 = %.4f ft)", n0,
        problem.x0[kMassEnergy]));
  }
  auto yf_or = solver.FinalState(solution);
  if (!yf_or.ok()) return yf_or.status();
  const Vec8 yf = *yf_or;
  path.problem = problem;
  path.solution = std::move(solution);
  path.liftoff_energy_ft = problem.x0[kMassEnergy];
  path.final_time_s = path.solution.node_times_s.back();
  path.initial_load_factor = n0;
  path.final_load_factor = sys.LoadFactor(yf);
  path.final_weight_lbf = yf[kMassWeight];
  path.statistics.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return path;
}

}  // namespace gtgen::core
