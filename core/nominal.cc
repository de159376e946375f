#include "core/nominal.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <unsupported/Eigen/MatrixFunctions>

#include "absl/strings/str_format.h"

namespace gtgen::core {

namespace {

// Everything one continuation needs.
struct Context {
  const StateEulerSystem* system;
  ShootingSolver* solver;
  NominalOptions options;
  NominalPath* path;
  std::function<void(const std::string&, double)> progress;
  double terrain_ft;

  void Log(const std::string& line) { path->log.push_back(line); }

  // Solves in place; on success updates statistics. Returns the report.
  SolveReport Solve(const ShootingProblem& p, ShootingSolution* s) {
    SolveReport r = solver->Solve(p, s);
    path->statistics.solves += 1;
    path->statistics.newton_iterations.push_back(r.iterations);
    return r;
  }

  Vec6 Initial(const ShootingProblem& p, const ShootingSolution& s) const {
    Vec6 y = s.nodes[0];
    y.head<3>() = p.x0;
    return y;
  }

  absl::StatusOr<Vec6> Final(const ShootingSolution& s) { return solver->FinalState(s); }
};

// A guess on new node times from an old solution whose times are mapped by
// `map_old_time(new_time)`.
absl::Status Resample(ShootingSolver& solver, const ShootingSolution& old,
                      const std::vector<double>& new_times,
                      const std::function<double(double)>& old_time_of,
                      ShootingSolution* out) {
  out->node_times_s = new_times;
  out->nodes.resize(new_times.size() - 1);
  for (size_t k = 0; k + 1 < new_times.size(); ++k) {
    auto y = solver.StateAt(old, old_time_of(new_times[k]));
    if (!y.ok()) return y.status();
    out->nodes[k] = *y;
  }
  return absl::OkStatus();
}

// Secant predictor of a continuation in a scalar parameter p: the guess at p
// extrapolated linearly from converged solutions `a` (at p_a) and `b` (at
// p_b) on the same nodes. Falls back to `b` (a zero-order guess) when the
// nodes differ, the parameters coincide, or the extrapolation would put
// lambda_E >= 0 at a node (C_L would not minimize H there).
ShootingSolution Predict(const ShootingSolution* a, double p_a, const ShootingSolution& b,
                         double p_b, double p) {
  if (a == nullptr || a->node_times_s != b.node_times_s || a->nodes.size() != b.nodes.size() ||
      p_a == p_b) {
    return b;
  }
  const double w = (p - p_b) / (p_b - p_a);
  ShootingSolution out = b;
  for (size_t k = 0; k < b.nodes.size(); ++k) {
    out.nodes[k] = b.nodes[k] + w * (b.nodes[k] - a->nodes[k]);
    if (!(out.nodes[k][kLambdaE] < 0.0)) return b;
  }
  return out;
}

// Lengthens the horizon to t_f_new with the guess stretched over the last
// `tail_s` seconds (the climb before it is kept).
absl::Status StretchTail(Context& c, const ShootingProblem& problem, double tf_new, double tail_s,
                         ShootingSolution* solution, SolveReport* report) {
  const double tf = solution->node_times_s.back();
  const double t_keep = std::max(0.0, tf - tail_s);
  const double ratio = (tf_new - t_keep) / (tf - t_keep);
  std::vector<double> times;
  for (double t : solution->node_times_s) {
    if (t <= t_keep) times.push_back(t);
  }
  const std::vector<double> tail = UniformNodeTimes(t_keep, tf_new, c.options.max_arc_s);
  for (size_t k = (times.empty() || times.back() < t_keep ? 0 : 1); k < tail.size(); ++k) {
    times.push_back(tail[k]);
  }
  ShootingSolution guess;
  absl::Status st = Resample(
      *c.solver, *solution, times,
      [&](double t) { return t <= t_keep ? t : t_keep + (t - t_keep) / ratio; }, &guess);
  if (!st.ok()) return st;
  *report = c.Solve(problem, &guess);
  if (!report->converged()) {
    return absl::InternalError(absl::StrFormat("final-time stretch to %.3f s: %s", tf_new,
                                               DescribeSolve(*report)));
  }
  *solution = std::move(guess);
  return absl::OkStatus();
}

}  // namespace

Vec6 ShootingScale(const DashPoint& dash) {
  Vec6 s;
  s << std::max(dash.energy_ft, 1e4), std::max(dash.altitude_ft, 1e4), 1.0,
      std::abs(dash.lambda_e), std::abs(dash.lambda_e), std::max(std::abs(dash.lambda_gamma), 1.0);
  return s;
}

std::vector<double> UniformNodeTimes(double t0, double tf, double max_arc_s) {
  const int n = std::max(1, static_cast<int>(std::ceil((tf - t0) / max_arc_s - 1e-9)));
  std::vector<double> t(n + 1);
  for (int k = 0; k <= n; ++k) t[k] = t0 + (tf - t0) * k / n;
  t[n] = tf;
  return t;
}

absl::StatusOr<NominalPath> ComputeNominal(
    const StateEulerSystem& system, const DashPoint& dash, const NominalOptions& options,
    const std::function<void(const std::string&, double)>& progress,
    std::vector<std::string>* log, const NominalPath* warm) {
  const auto start = std::chrono::steady_clock::now();
  NominalPath path;
  struct LogCopy {
    NominalPath* path;
    std::vector<std::string>* out;
    ~LogCopy() {
      if (out) *out = path->log;
    }
  } log_copy{&path, log};
  path.dash = dash;
  path.final_weight_lbf = system.aircraft().weight_lbf();
  path.dash_weight_lbf = system.aircraft().weight_lbf();
  // Continuation runs at a looser tolerance (coarse_rtol); the last solves,
  // the lift-off refinement and the final polish at options.rtol.
  const NominalContinuationOptions& t = options.continuation;
  ShootingOptions so;
  so.rtol = std::max(options.rtol, t.coarse_rtol);
  so.tolerance = std::max(so.tolerance, t.coarse_tolerance_per_rtol * so.rtol);
  so.scale = ShootingScale(dash);
  so.threads = options.threads;
  auto solver_or = ShootingSolver::Create(system, so);
  if (!solver_or.ok()) return solver_or.status();
  ShootingSolver& solver = **solver_or;
  ShootingOptions fine_options = so;
  fine_options.rtol = options.rtol;
  fine_options.tolerance = ShootingOptions().tolerance;
  auto fine_or = ShootingSolver::Create(system, fine_options);
  if (!fine_or.ok()) return fine_or.status();
  Context c{&system, &solver, options, &path, progress,
            system.aircraft().limits().terrain_altitude_ft};
  auto report_progress = [&](const std::string& stage, double f) {
    if (progress) progress(stage, f);
  };

  ShootingProblem problem;
  ShootingSolution solution;
  SolveReport r;
  double horizon = 0.0;
  auto final_n = [&](const ShootingSolution& s) -> absl::StatusOr<double> {
    auto yf = c.Final(s);
    if (!yf.ok()) return yf.status();
    return system.LoadFactor(*yf);
  };
  Vec6 yd;
  yd << dash.energy_ft, dash.altitude_ft, 0.0, dash.lambda_e, dash.lambda_h, dash.lambda_gamma;
  if (warm != nullptr) {
    // Warm start from a converged path of a nearby model (a fairing
    // continuation): same start and horizon, this model's dash point.
    problem = warm->problem;
    problem.xf = yd.head<3>();
    solution = warm->solution;
    horizon = solution.node_times_s.back();
    r = c.Solve(problem, &solution);
    if (!r.converged()) {
      return absl::InternalError(absl::StrFormat(
          "nominal: warm start from the neighboring model: %s", DescribeSolve(r)));
    }
    c.Log(absl::StrFormat("warm start: %d iterations", r.iterations));
  } else {
    // ---- 1. Short problem along the slow stable eigenvector.
    Vec6 fd;
    Mat6 a;
    system.RhsAndJacobian(yd, &fd, &a);
    Eigen::EigenSolver<Mat6> eig(a);
    int slow = -1;
    for (int i = 0; i < 6; ++i) {
      const auto ev = eig.eigenvalues()[i];
      if (ev.real() < 0.0 && std::abs(ev.imag()) < t.real_eigenvalue_tolerance_per_s &&
          (slow < 0 || std::abs(ev.real()) < std::abs(eig.eigenvalues()[slow].real()))) {
        slow = i;
      }
    }
    if (slow < 0) {
      return absl::InternalError(
          "nominal: the linearized state-Euler system at the dash point has no real stable "
          "eigenvalue to approach along");
    }
    Vec6 v = eig.eigenvectors().col(slow).real();
    v *= -options.initial_energy_deficit_ft / v[kEnergy];
    c.Log(absl::StrFormat("dash eigenvalue %.6g s^-1 chosen for the approach",
                          eig.eigenvalues()[slow].real()));
    problem.xf = yd.head<3>();
    problem.x0 = (yd + v).head<3>();
    horizon = options.initial_horizon_s;
    {
      // Linear boundary-value solution: dx(T) = 0.
      const Mat6 phi = (a * horizon).exp();
      const Eigen::Vector3d dx0 = v.head<3>();
      const Eigen::Vector3d dl0 =
          -phi.topRightCorner<3, 3>().fullPivLu().solve(phi.topLeftCorner<3, 3>() * dx0);
      Vec6 dy0;
      dy0 << dx0, dl0;
      solution.node_times_s = UniformNodeTimes(0.0, horizon, options.max_arc_s);
      for (int k = 0; k < solution.arcs(); ++k) {
        const Mat6 pk = (a * solution.node_times_s[k]).exp();
        solution.nodes.push_back(yd + pk * dy0);
      }
    }
    r = c.Solve(problem, &solution);
    if (!r.converged()) {
      return absl::InternalError(absl::StrFormat(
          "nominal stage 1 (%.0f ft below the dash point, t_f = %.1f s): %s",
          options.initial_energy_deficit_ft, horizon, DescribeSolve(r)));
    }
    c.Log(absl::StrFormat("stage 1: t_f = %.2f s, %d iterations", horizon, r.iterations));
    // Lengthen the horizon until the final load factor is close to 1 (half the
    // tolerance, to leave room for the rest of the continuation).
    if (options.fixed_final_time_s <= 0.0) {
      for (int k = 0; k < t.max_horizon_lengthenings; ++k) {
        auto n = final_n(solution);
        if (!n.ok()) return n.status();
        c.Log(absl::StrFormat("stage 1: t_f = %.2f s, final load factor %.6f", horizon, *n));
        if (std::abs(*n - 1.0) <
            t.near_dash_load_factor_fraction * options.final_load_factor_tolerance) {
          break;
        }
        const double new_horizon = horizon * t.horizon_growth;
        absl::Status st = StretchTail(c, problem, new_horizon, new_horizon, &solution, &r);
        if (!st.ok()) return st;
        horizon = new_horizon;
      }
    }
    report_progress("nominal", 0.05);

    // ---- 2. Homotopy of the initial state at a fixed, long horizon: from the
    // stage-1 start to level flight at the terrain at the energy where the
    // energy-climb schedule leaves the terrain. The horizon allows the climb
    // (climb_time_factor x the energy-climb time) plus the stage-1 approach.
    {
      const auto climb = EnergyClimbSchedule(
          system.aircraft(), c.terrain_ft + t.climb_schedule_start_above_terrain_ft,
          dash.energy_ft - options.initial_energy_deficit_ft, t.climb_schedule_points);
      double e_target =
          c.terrain_ft + t.fallback_target_energy_fraction * (dash.energy_ft - c.terrain_ft);
      double climb_time = 0.0;
      for (size_t k = 0; k + 1 < climb.size(); ++k) {
        if (climb[k].altitude_ft <= c.terrain_ft + t.terrain_band_ft) e_target = climb[k].energy_ft;
        const double ps = 0.5 * (climb[k].specific_excess_power_ft_s +
                                 climb[k + 1].specific_excess_power_ft_s);
        if (climb[k].energy_ft >= e_target && ps > 0.0) {
          climb_time += (climb[k + 1].energy_ft - climb[k].energy_ft) / ps;
        }
      }
      const double horizon_h = horizon + t.climb_time_factor * climb_time;
      absl::Status st = StretchTail(c, problem, horizon_h, horizon_h, &solution, &r);
      if (!st.ok()) return st;
      horizon = horizon_h;
      c.Log(absl::StrFormat("stage 2: horizon %.2f s (energy-climb time %.2f s from %.1f ft)",
                            horizon, climb_time, e_target));
      const Eigen::Vector3d x_start = problem.x0;
      const Eigen::Vector3d x_end(e_target, c.terrain_ft, 0.0);
      double s_done = 0.0, ds = t.homotopy_initial_step;
      // The previous converged step, for the secant predictor.
      ShootingSolution previous;
      double s_previous = 0.0;
      bool have_previous = false;
      while (s_done < 1.0) {
        if (ds < t.homotopy_min_step) {
          return absl::InternalError(absl::StrFormat(
              "nominal stage 2 (initial-state homotopy) stalled at s = %.5f, E0 = %.1f ft, "
              "h0 = %.1f ft, gamma0 = %.5f rad: %s",
              s_done, problem.x0[0], problem.x0[1], problem.x0[2], DescribeSolve(r)));
        }
        const double s_new = std::min(1.0, s_done + ds);
        ShootingProblem trial = problem;
        trial.x0 = (1.0 - s_new) * x_start + s_new * x_end;
        ShootingSolution guess =
            Predict(have_previous ? &previous : nullptr, s_previous, solution, s_done, s_new);
        SolveReport tr = c.Solve(trial, &guess);
        if (!tr.converged()) {
          c.Log(absl::StrFormat("stage 2: s = %.5f rejected: %s", s_new, DescribeSolve(tr)));
          ds *= t.step_cut;
          continue;
        }
        problem = trial;
        previous = std::move(solution);
        s_previous = s_done;
        have_previous = true;
        solution = std::move(guess);
        r = tr;
        s_done = s_new;
        c.Log(absl::StrFormat("stage 2: s = %.5f, E0 = %.1f ft, h0 = %.1f ft, n(0) = %.4f, "
                              "%d iterations",
                              s_done, problem.x0[0], problem.x0[1],
                              system.LoadFactor(c.Initial(problem, solution)), tr.iterations));
        if (tr.iterations <= t.easy_solve_iterations) {
          ds = std::min(ds * t.step_growth, t.homotopy_max_step);
        }
        report_progress("nominal", 0.05 + 0.6 * s_done);
      }
    }

    // Stage 2 ends at level flight at the terrain (gamma0 = 0): no separate
    // path-angle homotopy is needed.
    c.Log(absl::StrFormat("stage 3: level start at E0 = %.1f ft, n(0) = %.6f", problem.x0[0],
                          system.LoadFactor(c.Initial(problem, solution))));
    report_progress("nominal", 0.7);
  }

  // ---- 3b. Lift-off energy: n(0) = 1 along (E, terrain, 0).
  auto n0_of = [&](const ShootingProblem& p, const ShootingSolution& s) {
    return system.LoadFactor(c.Initial(p, s));
  };
  // Moves the start to energy e_new at the same horizon. Guess: the current
  // path, extrapolated in energy from `other` (converged at start energy
  // e_other, same nodes) when given.
  auto move_to_energy = [&](double e_new, ShootingProblem* p, ShootingSolution* s,
                            SolveReport* rep, const ShootingSolution* other = nullptr,
                            double e_other = 0.0) -> bool {
    ShootingProblem trial = *p;
    trial.x0 = Eigen::Vector3d(e_new, c.terrain_ft, 0.0);
    ShootingSolution guess = Predict(other, e_other, *s, p->x0[0], e_new);
    *rep = c.Solve(trial, &guess);
    if (!rep->converged()) return false;
    *p = trial;
    *s = std::move(guess);
    return true;
  };
  // Walk in energy until n(0) - 1 changes sign, then secant.
  double n_cur = n0_of(problem, solution);
  double de = -std::copysign(
      std::min(t.liftoff_max_first_step_ft, t.liftoff_step_fraction * problem.x0[0]), n_cur - 1.0);
  ShootingProblem p_prev = problem;
  ShootingSolution s_prev = solution;
  double n_prev = n_cur;
  bool bracketed = std::abs(n_cur - 1.0) < t.liftoff_load_factor_tolerance;
  for (int k = 0; k < t.liftoff_max_walk_steps && !bracketed; ++k) {
    ShootingProblem p = problem;
    ShootingSolution s = solution;
    SolveReport rep;
    const bool walked = k > 0 && p_prev.x0[0] != problem.x0[0];
    if (walked) {
      // Aim at n(0) = 1 by the secant of the last two points when it points
      // the same way and lies within liftoff_secant_reach steps.
      const double slope = (n_cur - n_prev) / (problem.x0[0] - p_prev.x0[0]);
      const double de_secant = -(n_cur - 1.0) / slope;
      if (de_secant * de > 0.0 && std::abs(de_secant) <= t.liftoff_secant_reach * std::abs(de)) {
        de = de_secant;
      }
    }
    if (!move_to_energy(problem.x0[0] + de, &p, &s, &rep, walked ? &s_prev : nullptr,
                        p_prev.x0[0])) {
      de *= t.step_cut;
      if (std::abs(de) < t.liftoff_min_step_ft) {
        return absl::InternalError(absl::StrFormat(
            "nominal stage 3 (lift-off energy search) stalled at E0 = %.1f ft, n(0) = %.6f: %s",
            problem.x0[0], n_cur, DescribeSolve(rep)));
      }
      continue;
    }
    p_prev = problem;
    s_prev = solution;
    n_prev = n_cur;
    problem = p;
    solution = std::move(s);
    r = rep;
    n_cur = n0_of(problem, solution);
    c.Log(absl::StrFormat("stage 3: E0 = %.1f ft, n(0) = %.8f, t_f = %.2f s", problem.x0[0], n_cur,
                          solution.node_times_s.back()));
    if ((n_cur - 1.0) * (n_prev - 1.0) <= 0.0 ||
        std::abs(n_cur - 1.0) < t.liftoff_load_factor_tolerance) {
      bracketed = true;
    }
    if (rep.iterations <= t.easy_solve_iterations) de *= t.step_growth;
  }
  if (!bracketed) {
    return absl::InternalError(absl::StrFormat(
        "nominal stage 3: no energy with initial load factor 1 found (last E0 = %.1f ft, "
        "n(0) = %.6f)",
        problem.x0[0], n_cur));
  }
  // Secant (regula falsi, Illinois) between the two bracketing solutions.
  {
    double e_a = p_prev.x0[0], n_a = n_prev - 1.0;
    double e_b = problem.x0[0], n_b = n_cur - 1.0;
    // The last iterate before the current one, for the predictor.
    ShootingSolution s_last = s_prev;
    double e_last = e_a;
    for (int k = 0;
         k < t.liftoff_max_secant_iterations && std::abs(n_b) > t.liftoff_load_factor_tolerance;
         ++k) {
      const double e_new = e_b - n_b * (e_b - e_a) / (n_b - n_a);
      SolveReport rep;
      ShootingSolution s_before = solution;
      if (!move_to_energy(e_new, &problem, &solution, &rep, &s_last, e_last)) {
        return absl::InternalError(absl::StrFormat(
            "nominal stage 3 (lift-off secant) failed at E0 = %.3f ft: %s", e_new,
            DescribeSolve(rep)));
      }
      r = rep;
      s_last = std::move(s_before);
      e_last = e_b;
      const double n_new = n0_of(problem, solution) - 1.0;
      if (n_new * n_b < 0.0) {
        e_a = e_b;
        n_a = n_b;
      } else {
        n_a *= 0.5;  // Illinois
      }
      e_b = e_new;
      n_b = n_new;
      c.Log(absl::StrFormat("stage 3 secant: E0 = %.4f ft, n(0) - 1 = %.3e", e_b, n_b));
    }
  }
  report_progress("nominal", 0.85);

  // ---- 4. Final time: the shortest horizon with n(t_f) - 1 at 70% of the
  // tolerance (secant in t_f on the stretched or compressed tail), unless fixed.
  auto nf = final_n(solution);
  if (!nf.ok()) return nf.status();
  {
    auto set_tf = [&](double tf_new) -> absl::Status {
      const double tf = solution.node_times_s.back();
      return StretchTail(c, problem, tf_new, std::min(t.tail_fraction * tf, t.max_tail_s),
                         &solution, &r);
    };
    if (options.fixed_final_time_s > 0.0) {
      absl::Status st = set_tf(options.fixed_final_time_s);
      if (!st.ok()) return st;
    } else {
      const double goal = t.final_load_factor_goal_fraction * options.final_load_factor_tolerance;
      double t_a = solution.node_times_s.back(), g_a = (*nf - 1.0) - goal;
      // Second point: final_time_first_step_s longer or shorter.
      double t_b = t_a + (g_a > 0.0 ? t.final_time_first_step_s : -t.final_time_first_step_s);
      for (int k = 0; k < t.final_time_max_iterations && options.adjust_final_time; ++k) {
        absl::Status st = set_tf(t_b);
        if (!st.ok()) {
          // A shorter horizon can make the terminal manoeuvre leave the
          // model (lambda_E -> 0, report §2.2.4): keep the last converged
          // horizon if it meets the load-factor rule.
          if (std::abs(*nf - 1.0) < options.final_load_factor_tolerance) {
            c.Log(absl::StrFormat("stage 4: t_f = %.4f s not solvable (%s); keeping t_f = %.4f s",
                                  t_b, st.message(), solution.node_times_s.back()));
            break;
          }
          return st;
        }
        nf = final_n(solution);
        if (!nf.ok()) return nf.status();
        const double g_b = (*nf - 1.0) - goal;
        c.Log(absl::StrFormat("stage 4: t_f = %.4f s, n(t_f) = %.6f", t_b, *nf));
        if (std::abs(g_b) < t.final_time_goal_fraction * goal) break;
        double t_next = t_b - g_b * (t_b - t_a) / (g_b - g_a);
        t_next = std::clamp(t_next, t_b - t.final_time_max_step_s, t_b + t.final_time_max_step_s);
        t_a = t_b;
        g_a = g_b;
        t_b = t_next;
      }
    }
  }
  // Switch to the fine tolerance: polish, then the lift-off energy again at
  // the final horizon (n(0) depends weakly on t_f and on the tolerance).
  c.solver = fine_or->get();
  r = c.Solve(problem, &solution);
  if (!r.converged()) {
    return absl::InternalError(absl::StrFormat(
        "nominal: polish at rtol %.1e: %s", options.rtol, DescribeSolve(r)));
  }
  for (int k = 0; k < t.refinement_max_iterations; ++k) {
    const double n0 = n0_of(problem, solution) - 1.0;
    if (std::abs(n0) <= t.liftoff_load_factor_tolerance) break;
    // dn0/dE0 by a secant from a small step.
    const double step_ft = t.refinement_energy_step_ft;
    const double e0 = problem.x0[0];
    ShootingProblem p2 = problem;
    ShootingSolution s2 = solution;
    SolveReport rep;
    if (!move_to_energy(e0 - step_ft, &p2, &s2, &rep)) {
      return absl::InternalError(
          absl::StrFormat("nominal: lift-off refinement at E0 = %.3f ft: %s", e0,
                          DescribeSolve(rep)));
    }
    const double slope = (n0 - (n0_of(p2, s2) - 1.0)) / step_ft;
    const double e_new = e0 - n0 / slope;
    if (!move_to_energy(e_new, &problem, &solution, &rep, &s2, e0 - step_ft)) {
      return absl::InternalError(absl::StrFormat(
          "nominal: lift-off refinement at E0 = %.3f ft: %s", e_new, DescribeSolve(rep)));
    }
    r = rep;
    c.Log(absl::StrFormat("lift-off refinement: E0 = %.4f ft, n(0) - 1 = %.3e", e_new,
                          n0_of(problem, solution) - 1.0));
  }
  // Polish with one more solve (also gives the final report).
  r = c.Solve(problem, &solution);
  if (!r.converged()) {
    return absl::InternalError(absl::StrFormat("nominal final solve: %s", DescribeSolve(r)));
  }
  nf = final_n(solution);
  if (!nf.ok()) return nf.status();
  path.problem = problem;
  path.solution = solution;
  path.report = r;
  path.liftoff_energy_ft = problem.x0[0];
  path.final_time_s = solution.node_times_s.back();
  path.initial_load_factor = n0_of(problem, solution);
  path.final_load_factor = *nf;
  path.statistics.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  report_progress("nominal", 1.0);
  return path;
}

absl::StatusOr<NominalPath> ComputeNominalForAircraft(
    const Aircraft& aircraft, const NominalOptions& options,
    const std::function<void(const std::string&, double)>& progress) {
  auto dash = FindDashPoint(aircraft);
  if (!dash.ok()) return dash.status();
  StateEulerSystem system(aircraft);
  std::vector<std::string> log;
  auto direct = ComputeNominal(system, *dash, options, progress, &log);
  const AircraftLimits target = aircraft.limits();
  const bool fairings = target.mach_max > 0.0 || target.dynamic_pressure_max_psf > 0.0;
  if (direct.ok() || !fairings) return direct;
  // Continuation in the fairing gains, from 1 / softening of their values.
  const NominalFairingOptions& fairing = options.fairing;
  std::vector<std::string> history = {
      absl::StrFormat("direct route failed: %s", direct.status().message())};
  AircraftLimits soft = target;
  soft.mach_fairing_gain /= fairing.softening;
  soft.dynamic_pressure_fairing_gain /= fairing.softening;
  auto model = std::make_unique<Aircraft>(aircraft.WithLimits(soft));
  auto model_dash = FindDashPoint(*model);
  if (!model_dash.ok()) return model_dash.status();
  auto model_system = std::make_unique<StateEulerSystem>(*model);
  auto path = ComputeNominal(*model_system, *model_dash, options, nullptr);
  if (!path.ok()) {
    return absl::InternalError(absl::StrFormat(
        "nominal: %s; with fairing gains / %.0f: %s", history[0], fairing.softening,
        path.status().message()));
  }
  double scale = 1.0 / fairing.softening;
  double step = fairing.max_gain_step;
  SolveStatistics total = path->statistics;
  while (scale < 1.0) {
    const double next = std::min(1.0, scale * step);
    NominalOptions step_options = options;
    step_options.adjust_final_time = next >= 1.0;  // t_f chosen for the aircraft's own model
    AircraftLimits l = target;
    l.mach_fairing_gain = target.mach_fairing_gain * next;
    l.dynamic_pressure_fairing_gain = target.dynamic_pressure_fairing_gain * next;
    auto next_model = std::make_unique<Aircraft>(aircraft.WithLimits(l));
    auto next_dash = FindDashPoint(*next_model);
    if (!next_dash.ok()) return next_dash.status();
    auto next_system = std::make_unique<StateEulerSystem>(*next_model);
    auto next_path =
        ComputeNominal(*next_system, *next_dash, step_options, nullptr, nullptr, &*path);
    if (!next_path.ok()) {
      step = std::sqrt(step);
      if (step < fairing.min_gain_step) {
        return absl::InternalError(absl::StrFormat(
            "nominal: fairing-gain continuation stalled at %.3f of the gains: %s", scale,
            next_path.status().message()));
      }
      continue;
    }
    history.push_back(absl::StrFormat("fairing gains x %.4f: E0 = %.3f ft, t_f = %.3f s",
                                      next, next_path->liftoff_energy_ft,
                                      next_path->final_time_s));
    total.solves += next_path->statistics.solves;
    total.newton_iterations.insert(total.newton_iterations.end(),
                                   next_path->statistics.newton_iterations.begin(),
                                   next_path->statistics.newton_iterations.end());
    total.wall_s += next_path->statistics.wall_s;
    path = std::move(next_path);
    model = std::move(next_model);
    model_system = std::move(next_system);
    scale = next;
    if (progress) progress("nominal", scale);
  }
  // The last model has the aircraft's own gains: its dash point is *dash.
  path->dash = *dash;
  path->statistics = total;
  path->log.insert(path->log.begin(), history.begin(), history.end());
  return path;
}

}  // namespace gtgen::core
