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

// Fractions of the work reported to `progress` at the end of stages 1, 2
// and 3 (stage 2 reports kProgressNearDash + kProgressHomotopySpan x s on
// the way). A display hint only: no effect on the path.
constexpr double kProgressNearDash = 0.05;
constexpr double kProgressHomotopySpan = 0.6;
constexpr double kProgressLevelStart = 0.7;
constexpr double kProgressLiftoff = 0.85;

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

// Everything one continuation needs.
struct Context {
  const StateEulerSystem* system;
  ShootingSolver* solver;
  NominalOptions options;
  NominalPath* path;
  std::function<void(const std::string&, double)> progress;
  double terrain_ft;

  const NominalContinuationOptions& tuning() const { return options.continuation; }

  void Log(const std::string& line) { path->log.push_back(line); }

  void Progress(double fraction) {
    if (progress) progress("nominal", fraction);
  }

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

  // n(0) and n(t_f) of a solution.
  double InitialLoadFactor(const ShootingProblem& p, const ShootingSolution& s) const {
    return system->LoadFactor(Initial(p, s));
  }
  absl::StatusOr<double> FinalLoadFactor(const ShootingSolution& s) {
    auto yf = Final(s);
    if (!yf.ok()) return yf.status();
    return system->LoadFactor(*yf);
  }

  // Moves the start to level flight at the terrain at energy e_new [ft], same
  // horizon. Guess: the current path, extrapolated in energy from `other`
  // (converged at start energy e_other, same nodes) when given. On success
  // replaces *p and *s; always sets *rep. Returns whether the solve converged.
  bool MoveToEnergy(double e_new, ShootingProblem* p, ShootingSolution* s, SolveReport* rep,
                    const ShootingSolution* other = nullptr, double e_other = 0.0) {
    ShootingProblem trial = *p;
    trial.x0 = Eigen::Vector3d(e_new, terrain_ft, 0.0);
    ShootingSolution guess = Predict(other, e_other, *s, p->x0[0], e_new);
    *rep = Solve(trial, &guess);
    if (!rep->converged()) return false;
    *p = trial;
    *s = std::move(guess);
    return true;
  }
};

// The continuation's current point: a converged problem, its solution, the
// report of the solve that gave it, and (stages 1-2) its horizon [s].
struct Iterate {
  ShootingProblem problem;
  ShootingSolution solution;
  SolveReport report;
  double horizon_s = 0.0;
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

// The state-Euler state (E, h, gamma, lambda_E, lambda_h, lambda_gamma) at
// the dash point.
Vec6 DashState(const DashPoint& dash) {
  Vec6 yd;
  yd << dash.energy_ft, dash.altitude_ft, 0.0, dash.lambda_e, dash.lambda_h, dash.lambda_gamma;
  return yd;
}

// The shooting options of the continuation (coarse tolerances, see
// NominalContinuationOptions) and of the polish (options.rtol, the default
// Newton tolerance).
ShootingOptions CoarseShootingOptions(const DashPoint& dash, const NominalOptions& options) {
  ShootingOptions so;
  so.rtol = std::max(options.rtol, options.continuation.coarse_rtol);
  so.tolerance = std::max(so.tolerance, options.continuation.coarse_tolerance_per_rtol * so.rtol);
  so.scale = ShootingScale(dash);
  so.threads = options.threads;
  return so;
}
ShootingOptions FineShootingOptions(const ShootingOptions& coarse, const NominalOptions& options) {
  ShootingOptions fine = coarse;
  fine.rtol = options.rtol;
  fine.tolerance = ShootingOptions().tolerance;
  return fine;
}

// Warm start (instead of stages 1-3) from a converged path of a nearby model
// (a fairing continuation): same start and horizon, this model's dash point.
absl::Status WarmStart(Context& c, const NominalPath& warm, const Vec6& yd, Iterate* it) {
  it->problem = warm.problem;
  it->problem.xf = yd.head<3>();
  it->solution = warm.solution;
  it->horizon_s = it->solution.node_times_s.back();
  it->report = c.Solve(it->problem, &it->solution);
  if (!it->report.converged()) {
    return absl::InternalError(absl::StrFormat(
        "nominal: warm start from the neighboring model: %s", DescribeSolve(it->report)));
  }
  c.Log(absl::StrFormat("warm start: %d iterations", it->report.iterations));
  return absl::OkStatus();
}

// Stage 1a: the Jacobian `a` of the state-Euler system at the dash state yd
// and the direction of approach `v`: the eigenvector of the slowest real
// stable eigenvalue, scaled to an energy initial_energy_deficit_ft below E_d.
absl::Status SlowStableDirection(Context& c, const Vec6& yd, Mat6* a, Vec6* v) {
  Vec6 fd;
  c.system->RhsAndJacobian(yd, &fd, a);
  Eigen::EigenSolver<Mat6> eig(*a);
  int slow = -1;
  for (int i = 0; i < 6; ++i) {
    const auto ev = eig.eigenvalues()[i];
    if (ev.real() < 0.0 && std::abs(ev.imag()) < c.tuning().real_eigenvalue_tolerance_per_s &&
        (slow < 0 || std::abs(ev.real()) < std::abs(eig.eigenvalues()[slow].real()))) {
      slow = i;
    }
  }
  if (slow < 0) {
    return absl::InternalError(
        "nominal: the linearized state-Euler system at the dash point has no real stable "
        "eigenvalue to approach along");
  }
  *v = eig.eigenvectors().col(slow).real();
  *v *= -c.options.initial_energy_deficit_ft / (*v)[kEnergy];
  c.Log(absl::StrFormat("dash eigenvalue %.6g s^-1 chosen for the approach",
                        eig.eigenvalues()[slow].real()));
  return absl::OkStatus();
}

// Stage 1b: the guess of the linear boundary-value problem dy' = a dy from
// dx(0) = v.head<3>() to dx(horizon_s) = 0, at the nodes of [0, horizon_s].
ShootingSolution LinearGuess(const Mat6& a, const Vec6& yd, const Vec6& v, double horizon_s,
                             double max_arc_s) {
  const Mat6 phi = (a * horizon_s).exp();
  const Eigen::Vector3d dx0 = v.head<3>();
  const Eigen::Vector3d dl0 =
      -phi.topRightCorner<3, 3>().fullPivLu().solve(phi.topLeftCorner<3, 3>() * dx0);
  Vec6 dy0;
  dy0 << dx0, dl0;
  ShootingSolution solution;
  solution.node_times_s = UniformNodeTimes(0.0, horizon_s, max_arc_s);
  for (int k = 0; k < solution.arcs(); ++k) {
    const Mat6 pk = (a * solution.node_times_s[k]).exp();
    solution.nodes.push_back(yd + pk * dy0);
  }
  return solution;
}

// Stage 1c: lengthens the horizon until the final load factor is close to 1
// (a fraction of the tolerance, to leave room for the rest of the
// continuation).
absl::Status LengthenHorizon(Context& c, Iterate* it) {
  const NominalContinuationOptions& t = c.tuning();
  for (int k = 0; k < t.max_horizon_lengthenings; ++k) {
    auto n = c.FinalLoadFactor(it->solution);
    if (!n.ok()) return n.status();
    c.Log(absl::StrFormat("stage 1: t_f = %.2f s, final load factor %.6f", it->horizon_s, *n));
    if (std::abs(*n - 1.0) <
        t.near_dash_load_factor_fraction * c.options.final_load_factor_tolerance) {
      break;
    }
    const double new_horizon = it->horizon_s * t.horizon_growth;
    absl::Status st =
        StretchTail(c, it->problem, new_horizon, new_horizon, &it->solution, &it->report);
    if (!st.ok()) return st;
    it->horizon_s = new_horizon;
  }
  return absl::OkStatus();
}

// Stage 1: the short problem from just below the dash point along the slow
// stable eigenvector, solved from the linear guess at initial_horizon_s, its
// horizon then lengthened (unless the final time is fixed).
absl::Status SolveNearDashStage(Context& c, const Vec6& yd, Iterate* it) {
  Mat6 a;
  Vec6 v;
  if (absl::Status st = SlowStableDirection(c, yd, &a, &v); !st.ok()) return st;
  it->problem.xf = yd.head<3>();
  it->problem.x0 = (yd + v).head<3>();
  it->horizon_s = c.options.initial_horizon_s;
  it->solution = LinearGuess(a, yd, v, it->horizon_s, c.options.max_arc_s);
  it->report = c.Solve(it->problem, &it->solution);
  if (!it->report.converged()) {
    return absl::InternalError(absl::StrFormat(
        "nominal stage 1 (%.0f ft below the dash point, t_f = %.1f s): %s",
        c.options.initial_energy_deficit_ft, it->horizon_s, DescribeSolve(it->report)));
  }
  c.Log(absl::StrFormat("stage 1: t_f = %.2f s, %d iterations", it->horizon_s,
                        it->report.iterations));
  if (c.options.fixed_final_time_s <= 0.0) {
    if (absl::Status st = LengthenHorizon(c, it); !st.ok()) return st;
  }
  c.Progress(kProgressNearDash);
  return absl::OkStatus();
}

// Where stage 2 ends: the energy [ft] at which the energy-climb schedule
// leaves the terrain, and the schedule's climb time [s] from there.
struct LevelStart {
  double energy_ft;
  double climb_time_s;
};

// Stage 2a: scans the energy-climb schedule (report §2.3) for the level start.
LevelStart PlanLevelStart(const Context& c, const DashPoint& dash) {
  const NominalContinuationOptions& t = c.tuning();
  const auto climb = EnergyClimbSchedule(
      c.system->aircraft(), c.terrain_ft + t.climb_schedule_start_above_terrain_ft,
      dash.energy_ft - c.options.initial_energy_deficit_ft, t.climb_schedule_points);
  double e_target =
      c.terrain_ft + t.fallback_target_energy_fraction * (dash.energy_ft - c.terrain_ft);
  double climb_time = 0.0;
  for (size_t k = 0; k + 1 < climb.size(); ++k) {
    if (climb[k].altitude_ft <= c.terrain_ft + t.terrain_band_ft) e_target = climb[k].energy_ft;
    // Trapezoidal mean of P_s over the step, dt = dE / P_s.
    const double ps = 0.5 * (climb[k].specific_excess_power_ft_s +
                             climb[k + 1].specific_excess_power_ft_s);
    if (climb[k].energy_ft >= e_target && ps > 0.0) {
      climb_time += (climb[k + 1].energy_ft - climb[k].energy_ft) / ps;
    }
  }
  return {e_target, climb_time};
}

// Stage 2: homotopy of the initial state at a fixed, long horizon, on the
// straight line x0(s) = (1 - s) x_start + s x_end from the stage-1 start to
// level flight at the terrain at the level-start energy. The horizon allows
// the climb (climb_time_factor x the energy-climb time) plus the stage-1
// approach. Each step is predicted by the secant of the last two solutions.
absl::Status HomotopyToTerrain(Context& c, const DashPoint& dash, Iterate* it) {
  const NominalContinuationOptions& t = c.tuning();
  const LevelStart level = PlanLevelStart(c, dash);
  const double horizon_h = it->horizon_s + t.climb_time_factor * level.climb_time_s;
  absl::Status st = StretchTail(c, it->problem, horizon_h, horizon_h, &it->solution, &it->report);
  if (!st.ok()) return st;
  it->horizon_s = horizon_h;
  c.Log(absl::StrFormat("stage 2: horizon %.2f s (energy-climb time %.2f s from %.1f ft)",
                        it->horizon_s, level.climb_time_s, level.energy_ft));
  const Eigen::Vector3d x_start = it->problem.x0;
  const Eigen::Vector3d x_end(level.energy_ft, c.terrain_ft, 0.0);
  double s_done = 0.0, ds = t.homotopy_initial_step;
  // The previous converged step, for the secant predictor.
  ShootingSolution previous;
  double s_previous = 0.0;
  bool have_previous = false;
  // Steps tried (accepted and rejected): the homotopy's cap.
  int steps = 0;
  while (s_done < 1.0) {
    if (ds < t.homotopy_min_step) {
      const Eigen::Vector3d& x0 = it->problem.x0;
      return absl::InternalError(absl::StrFormat(
          "nominal stage 2 (initial-state homotopy) stalled at s = %.5f, E0 = %.1f ft, "
          "h0 = %.1f ft, gamma0 = %.5f rad: %s",
          s_done, x0[0], x0[1], x0[2], DescribeSolve(it->report)));
    }
    if (steps >= c.options.max_continuation_steps) {
      const Eigen::Vector3d& x0 = it->problem.x0;
      return absl::InternalError(absl::StrFormat(
          "nominal stage 2 (initial-state homotopy): %d steps (max_continuation_steps) "
          "reached s = %.5f only, E0 = %.1f ft, h0 = %.1f ft, gamma0 = %.5f rad",
          steps, s_done, x0[0], x0[1], x0[2]));
    }
    ++steps;
    const double s_new = std::min(1.0, s_done + ds);
    ShootingProblem trial = it->problem;
    trial.x0 = (1.0 - s_new) * x_start + s_new * x_end;
    ShootingSolution guess =
        Predict(have_previous ? &previous : nullptr, s_previous, it->solution, s_done, s_new);
    SolveReport tr = c.Solve(trial, &guess);
    if (!tr.converged()) {
      c.Log(absl::StrFormat("stage 2: s = %.5f rejected: %s", s_new, DescribeSolve(tr)));
      ds *= t.step_cut;
      continue;
    }
    it->problem = trial;
    previous = std::move(it->solution);
    s_previous = s_done;
    have_previous = true;
    it->solution = std::move(guess);
    it->report = tr;
    s_done = s_new;
    c.Log(absl::StrFormat("stage 2: s = %.5f, E0 = %.1f ft, h0 = %.1f ft, n(0) = %.4f, "
                          "%d iterations",
                          s_done, it->problem.x0[0], it->problem.x0[1],
                          c.InitialLoadFactor(it->problem, it->solution), tr.iterations));
    if (tr.iterations <= t.easy_solve_iterations) {
      ds = std::min(ds * t.step_growth, t.homotopy_max_step);
    }
    c.Progress(kProgressNearDash + kProgressHomotopySpan * s_done);
  }
  return absl::OkStatus();
}

// Stages 1-2 from the dash point to level flight at the terrain. Stage 2 ends
// at gamma0 = 0: no separate path-angle homotopy is needed.
absl::Status ReachLevelStart(Context& c, const DashPoint& dash, const Vec6& yd, Iterate* it) {
  if (absl::Status st = SolveNearDashStage(c, yd, it); !st.ok()) return st;
  if (absl::Status st = HomotopyToTerrain(c, dash, it); !st.ok()) return st;
  c.Log(absl::StrFormat("stage 3: level start at E0 = %.1f ft, n(0) = %.6f", it->problem.x0[0],
                        c.InitialLoadFactor(it->problem, it->solution)));
  c.Progress(kProgressLevelStart);
  return absl::OkStatus();
}

// Two start energies with n(0) - 1 of opposite signs (or one with n(0) = 1):
// the earlier (`p_prev`, `s_prev`, n(0) = n_prev) and the current iterate
// (n(0) = n_cur).
struct LiftoffBracket {
  ShootingProblem p_prev;
  ShootingSolution s_prev;
  double n_prev;
  double n_cur;
};

// Stage 3a: walks the start energy along level flight at the terrain until
// n(0) - 1 changes sign. Steps aim at n(0) = 1 by the secant of the last two
// points when it is reasonable; failed steps are cut, easy ones grown.
absl::StatusOr<LiftoffBracket> BracketLiftoffEnergy(Context& c, Iterate* it) {
  const NominalContinuationOptions& t = c.tuning();
  ShootingProblem& problem = it->problem;
  ShootingSolution& solution = it->solution;
  double n_cur = c.InitialLoadFactor(problem, solution);
  double de = -std::copysign(std::min(t.liftoff_max_first_step_ft,
                                      t.liftoff_step_fraction * problem.x0[0]),
                             n_cur - 1.0);
  LiftoffBracket b{problem, solution, n_cur, n_cur};
  bool bracketed = std::abs(n_cur - 1.0) < t.liftoff_load_factor_tolerance;
  for (int k = 0; k < t.liftoff_max_walk_steps && !bracketed; ++k) {
    ShootingProblem p = problem;
    ShootingSolution s = solution;
    SolveReport rep;
    const bool walked = k > 0 && b.p_prev.x0[0] != problem.x0[0];
    if (walked) {
      // Aim at n(0) = 1 by the secant of the last two points when it points
      // the same way and lies within liftoff_secant_reach steps.
      const double slope = (n_cur - b.n_prev) / (problem.x0[0] - b.p_prev.x0[0]);
      const double de_secant = -(n_cur - 1.0) / slope;
      if (de_secant * de > 0.0 && std::abs(de_secant) <= t.liftoff_secant_reach * std::abs(de)) {
        de = de_secant;
      }
    }
    if (!c.MoveToEnergy(problem.x0[0] + de, &p, &s, &rep, walked ? &b.s_prev : nullptr,
                        b.p_prev.x0[0])) {
      de *= t.step_cut;
      if (std::abs(de) < t.liftoff_min_step_ft) {
        return absl::InternalError(absl::StrFormat(
            "nominal stage 3 (lift-off energy search) stalled at E0 = %.1f ft, n(0) = %.6f: %s",
            problem.x0[0], n_cur, DescribeSolve(rep)));
      }
      continue;
    }
    b.p_prev = problem;
    b.s_prev = solution;
    b.n_prev = n_cur;
    problem = p;
    solution = std::move(s);
    it->report = rep;
    n_cur = c.InitialLoadFactor(problem, solution);
    c.Log(absl::StrFormat("stage 3: E0 = %.1f ft, n(0) = %.8f, t_f = %.2f s", problem.x0[0], n_cur,
                          solution.node_times_s.back()));
    if ((n_cur - 1.0) * (b.n_prev - 1.0) <= 0.0 ||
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
  b.n_cur = n_cur;
  return b;
}
// Stage 3b: the secant (regula falsi, Illinois: the retained end's value is
// halved when the same end is kept) between the two bracketing solutions.
absl::Status SecantLiftoffEnergy(Context& c, const LiftoffBracket& b, Iterate* it) {
  const NominalContinuationOptions& t = c.tuning();
  double e_a = b.p_prev.x0[0], n_a = b.n_prev - 1.0;
  double e_b = it->problem.x0[0], n_b = b.n_cur - 1.0;
  // The last iterate before the current one, for the predictor.
  ShootingSolution s_last = b.s_prev;
  double e_last = e_a;
  for (int k = 0;
       k < t.liftoff_max_secant_iterations && std::abs(n_b) > t.liftoff_load_factor_tolerance;
       ++k) {
    const double e_new = e_b - n_b * (e_b - e_a) / (n_b - n_a);
    SolveReport rep;
    ShootingSolution s_before = it->solution;
    if (!c.MoveToEnergy(e_new, &it->problem, &it->solution, &rep, &s_last, e_last)) {
      return absl::InternalError(absl::StrFormat(
          "nominal stage 3 (lift-off secant) failed at E0 = %.3f ft: %s", e_new,
          DescribeSolve(rep)));
    }
    it->report = rep;
    s_last = std::move(s_before);
    e_last = e_b;
    const double n_new = c.InitialLoadFactor(it->problem, it->solution) - 1.0;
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
  return absl::OkStatus();
}

// Stage 3: the lift-off energy, n(0) = 1 along (E, terrain, 0) (report §2.7),
// at the continuation's tolerance.
absl::Status FindLiftoffEnergy(Context& c, Iterate* it) {
  absl::StatusOr<LiftoffBracket> bracket = BracketLiftoffEnergy(c, it);
  if (!bracket.ok()) return bracket.status();
  if (absl::Status st = SecantLiftoffEnergy(c, *bracket, it); !st.ok()) return st;
  c.Progress(kProgressLiftoff);
  return absl::OkStatus();
}

// Stage 4a: moves the final time to tf_new [s], re-stretching the tail.
absl::Status SetFinalTime(Context& c, double tf_new, Iterate* it) {
  const NominalContinuationOptions& t = c.tuning();
  const double tf = it->solution.node_times_s.back();
  return StretchTail(c, it->problem, tf_new, std::min(t.tail_fraction * tf, t.max_tail_s),
                     &it->solution, &it->report);
}

// Stage 4b: the shortest horizon with n(t_f) - 1 at the goal (a fraction of
// the tolerance), by a secant in t_f from the stage-3 horizon, where
// n(t_f) = nf. A horizon that does not solve ends the secant when the last
// converged one meets the load-factor rule.
absl::Status SecantFinalTime(Context& c, double nf, Iterate* it) {
  const NominalContinuationOptions& t = c.tuning();
  const double goal = t.final_load_factor_goal_fraction * c.options.final_load_factor_tolerance;
  double t_a = it->solution.node_times_s.back(), g_a = (nf - 1.0) - goal;
  double t_b = t_a + (g_a > 0.0 ? t.final_time_first_step_s : -t.final_time_first_step_s);
  for (int k = 0; k < t.final_time_max_iterations && c.options.adjust_final_time; ++k) {
    absl::Status st = SetFinalTime(c, t_b, it);
    if (!st.ok()) {
      // A shorter horizon can make the terminal manoeuvre leave the
      // model (lambda_E -> 0, report §2.2.4): keep the last converged
      // horizon if it meets the load-factor rule.
      if (std::abs(nf - 1.0) < c.options.final_load_factor_tolerance) {
        c.Log(absl::StrFormat("stage 4: t_f = %.4f s not solvable (%s); keeping t_f = %.4f s",
                              t_b, st.message(), it->solution.node_times_s.back()));
        break;
      }
      return st;
    }
    absl::StatusOr<double> n = c.FinalLoadFactor(it->solution);
    if (!n.ok()) return n.status();
    nf = *n;
    const double g_b = (nf - 1.0) - goal;
    c.Log(absl::StrFormat("stage 4: t_f = %.4f s, n(t_f) = %.6f", t_b, nf));
    if (std::abs(g_b) < t.final_time_goal_fraction * goal) break;
    double t_next = t_b - g_b * (t_b - t_a) / (g_b - g_a);
    t_next = std::clamp(t_next, t_b - t.final_time_max_step_s, t_b + t.final_time_max_step_s);
    t_a = t_b;
    g_a = g_b;
    t_b = t_next;
  }
  return absl::OkStatus();
}

// Stage 4: the final time, fixed_final_time_s when given, else by the secant
// (which adjust_final_time = false skips).
absl::Status AdjustFinalTime(Context& c, Iterate* it) {
  absl::StatusOr<double> nf = c.FinalLoadFactor(it->solution);
  if (!nf.ok()) return nf.status();
  if (c.options.fixed_final_time_s > 0.0) return SetFinalTime(c, c.options.fixed_final_time_s, it);
  return SecantFinalTime(c, *nf, it);
}

// Polish b: the lift-off energy again at the final horizon and the fine
// tolerance (n(0) depends weakly on t_f and on the tolerance): Newton steps
// with dn(0)/dE0 from a backward difference.
absl::Status RefineLiftoffEnergy(Context& c, Iterate* it) {
  const NominalContinuationOptions& t = c.tuning();
  const double de = t.refinement_energy_step_ft;
  for (int k = 0; k < t.refinement_max_iterations; ++k) {
    const double n0 = c.InitialLoadFactor(it->problem, it->solution) - 1.0;
    if (std::abs(n0) <= t.liftoff_load_factor_tolerance) break;
    const double e0 = it->problem.x0[0];
    ShootingProblem p2 = it->problem;
    ShootingSolution s2 = it->solution;
    SolveReport rep;
    if (!c.MoveToEnergy(e0 - de, &p2, &s2, &rep)) {
      return absl::InternalError(
          absl::StrFormat("nominal: lift-off refinement at E0 = %.3f ft: %s", e0,
                          DescribeSolve(rep)));
    }
    const double slope = (n0 - (c.InitialLoadFactor(p2, s2) - 1.0)) / de;
    const double e_new = e0 - n0 / slope;
    if (!c.MoveToEnergy(e_new, &it->problem, &it->solution, &rep, &s2, e0 - de)) {
      return absl::InternalError(absl::StrFormat(
          "nominal: lift-off refinement at E0 = %.3f ft: %s", e_new, DescribeSolve(rep)));
    }
    it->report = rep;
    c.Log(absl::StrFormat("lift-off refinement: E0 = %.4f ft, n(0) - 1 = %.3e", e_new,
                          c.InitialLoadFactor(it->problem, it->solution) - 1.0));
  }
  return absl::OkStatus();
}

// Polish: switches `c` to the fine solver (options.rtol) for good, solves,
// refines the lift-off energy, and solves once more (the final report).
absl::Status Polish(Context& c, ShootingSolver* fine, Iterate* it) {
  c.solver = fine;
  it->report = c.Solve(it->problem, &it->solution);
  if (!it->report.converged()) {
    return absl::InternalError(absl::StrFormat(
        "nominal: polish at rtol %.1e: %s", c.options.rtol, DescribeSolve(it->report)));
  }
  if (absl::Status st = RefineLiftoffEnergy(c, it); !st.ok()) return st;
  it->report = c.Solve(it->problem, &it->solution);
  if (!it->report.converged()) {
    return absl::InternalError(
        absl::StrFormat("nominal final solve: %s", DescribeSolve(it->report)));
  }
  return absl::OkStatus();
}

// Adds the solves, Newton iterations and wall time of `more` to *total.
void AppendStatistics(const SolveStatistics& more, SolveStatistics* total) {
  total->solves += more.solves;
  total->newton_iterations.insert(total->newton_iterations.end(), more.newton_iterations.begin(),
                                  more.newton_iterations.end());
  total->wall_s += more.wall_s;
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
  // The continuation runs at a looser tolerance; the last solves, the
  // lift-off refinement and the final polish at options.rtol.
  const ShootingOptions coarse_options = CoarseShootingOptions(dash, options);
  auto solver_or = ShootingSolver::Create(system, coarse_options);
  if (!solver_or.ok()) return solver_or.status();
  auto fine_or = ShootingSolver::Create(system, FineShootingOptions(coarse_options, options));
  if (!fine_or.ok()) return fine_or.status();
  Context c{&system, solver_or->get(), options, &path, progress,
            system.aircraft().limits().terrain_altitude_ft};

  Iterate it;
  const Vec6 yd = DashState(dash);
  // Stages 1-2 (or a warm start), 3, 4 and the polish, each from the last.
  absl::Status st =
      warm != nullptr ? WarmStart(c, *warm, yd, &it) : ReachLevelStart(c, dash, yd, &it);
  if (!st.ok()) return st;
  if (st = FindLiftoffEnergy(c, &it); !st.ok()) return st;
  if (st = AdjustFinalTime(c, &it); !st.ok()) return st;
  if (st = Polish(c, fine_or->get(), &it); !st.ok()) return st;

  absl::StatusOr<double> nf = c.FinalLoadFactor(it.solution);
  if (!nf.ok()) return nf.status();
  path.problem = it.problem;
  path.solution = it.solution;
  path.report = it.report;
  path.liftoff_energy_ft = it.problem.x0[0];
  path.final_time_s = it.solution.node_times_s.back();
  path.initial_load_factor = c.InitialLoadFactor(it.problem, it.solution);
  path.final_load_factor = *nf;
  path.statistics.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  c.Progress(1.0);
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
    AppendStatistics(next_path->statistics, &total);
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
