#include "core/pipeline.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <thread>

#include "absl/strings/str_format.h"
#include "core/mass_nominal.h"
#include "core/nominal.h"

namespace gtgen::core {

namespace {

constexpr double kMaxAgreementDigits = 16.0;
constexpr double kTableEndMarginS = 10.0;   // table end before the energy-to-go limit
constexpr double kMinEnergyToGoFt = 0.1;     // smallest tabulated energy-to-go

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

template <int N>
nlohmann::json VecToJson(const Eigen::Matrix<double, N, 1>& y) {
  return std::vector<double>(y.data(), y.data() + N);
}
nlohmann::json Vec6ToJson(const Vec6& y) { return VecToJson<6>(y); }

template <int N>
Eigen::Matrix<double, N, 1> VecFromJson(const nlohmann::json& j) {
  if (!j.is_array() || j.size() != static_cast<size_t>(N)) {
    throw std::runtime_error(absl::StrFormat("a state vector has %d components, not %d",
                                             j.is_array() ? static_cast<int>(j.size()) : 0, N));
  }
  Eigen::Matrix<double, N, 1> y;
  for (int i = 0; i < N; ++i) y[i] = j.at(i).get<double>();
  return y;
}
Vec6 Vec6FromJson(const nlohmann::json& j) { return VecFromJson<6>(j); }

template <int N>
nlohmann::json MatricesToJson(const std::vector<Eigen::Matrix<double, N, N>>& ms) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& m : ms) out.push_back(std::vector<double>(m.data(), m.data() + N * N));
  return out;  // column-major
}

template <int N>
std::vector<Eigen::Matrix<double, N, N>> MatricesFromJson(const nlohmann::json& j, int arcs,
                                                          const char* field) {
  std::vector<Eigen::Matrix<double, N, N>> out;
  for (const auto& m : j) {
    const std::vector<double> v = m.get<std::vector<double>>();
    if (v.size() != static_cast<size_t>(N * N)) {
      throw std::runtime_error(absl::StrFormat("%s: a matrix is not %dx%d", field, N, N));
    }
    out.push_back(Eigen::Map<const Eigen::Matrix<double, N, N>>(v.data()));
  }
  if (out.size() != static_cast<size_t>(arcs)) {
    throw std::runtime_error(absl::StrFormat("%s: not one matrix per arc of the solution", field));
  }
  return out;
}

template <int N>
nlohmann::json SolutionToJson(const ShootingSolutionT<N>& s) {
  nlohmann::json nodes = nlohmann::json::array();
  for (const auto& y : s.nodes) nodes.push_back(VecToJson<N>(y));
  return {{"node_times_s", s.node_times_s}, {"nodes", nodes}};
}

template <int N>
absl::StatusOr<ShootingSolutionT<N>> SolutionFromJson(const nlohmann::json& j) {
  try {
    ShootingSolutionT<N> s;
    s.node_times_s = j.at("node_times_s").get<std::vector<double>>();
    for (const auto& y : j.at("nodes")) s.nodes.push_back(VecFromJson<N>(y));
    if (s.node_times_s.size() < 2 || s.nodes.size() + 1 != s.node_times_s.size()) {
      return absl::InvalidArgumentError("solution: node count does not match node times");
    }
    return s;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("solution: %s", e.what()));
  }
}

Termination TerminationFromName(const std::string& name) {
  for (int t = 0; t <= static_cast<int>(Termination::kLineSearchFailed); ++t) {
    if (name == TerminationName(static_cast<Termination>(t))) return static_cast<Termination>(t);
  }
  return Termination::kMaxIterations;
}

SolveReport SolveReportFromJson(const nlohmann::json& j) {
  SolveReport r;
  r.termination = TerminationFromName(j.at("termination").get<std::string>());
  r.message = j.value("message", "");
  r.iterations = j.value("iterations", 0);
  r.residual_norm = j.value("residual_norm", 0.0);
  r.residual_history = j.value("residual_history", std::vector<double>());
  r.worst_node = j.value("worst_node", -1);
  r.hamiltonian_drift = j.value("hamiltonian_drift", 0.0);
  r.wall_s = j.value("wall_s", 0.0);
  r.rhs_evaluations = j.value("rhs_evaluations", 0L);
  r.jacobian_evaluations = j.value("jacobian_evaluations", 0L);
  r.integration_steps = j.value("integration_steps", 0L);
  return r;
}


}  // namespace

namespace {

// Range [ft] along a shooting solution of either system: x_r' = V cos(gamma)
// integrated beside it, arc by arc.
template <class System>
absl::StatusOr<double> RangeAlongT(const System& sys, const ShootingSolutionT<System::kDim>& s,
                                   const Eigen::Matrix<double, System::kStates, 1>& x0,
                                   double rtol,
                                   const Eigen::Matrix<double, System::kDim, 1>& scale) {
  constexpr int N = System::kDim;
  constexpr int n = System::kStates;
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  auto rhs = [&sys](double, const double* y, double* ydot) -> int {
    Eigen::Map<const Vec> yv(y);
    if (!System::Valid(yv)) return 1;
    Eigen::Map<Vec> out(ydot);
    out = sys.Rhs(yv);
    const double v = std::sqrt(2.0 * kGravityFtPerS2 * (y[kEnergy] - y[kAltitude]));
    ydot[N] = v * std::cos(y[kPathAngle]);
    return 0;
  };
  auto jac = [&sys](double, const double* y, double* j) -> int {
    Eigen::Map<const Vec> yv(y);
    if (!System::Valid(yv)) return 1;
    Vec f;
    Mat m;
    sys.RhsAndJacobian(yv, &f, &m);
    Eigen::Map<Eigen::Matrix<double, N + 1, N + 1>> out(j);
    out.setZero();
    out.template topLeftCorner<N, N>() = m;
    const double v = std::sqrt(2.0 * kGravityFtPerS2 * (y[kEnergy] - y[kAltitude]));
    out(N, kEnergy) = kGravityFtPerS2 / v * std::cos(y[kPathAngle]);
    out(N, kAltitude) = -kGravityFtPerS2 / v * std::cos(y[kPathAngle]);
    out(N, kPathAngle) = -v * std::sin(y[kPathAngle]);
    return 0;
  };
  IntegratorOptions io;
  io.rtol = rtol;
  io.atol.resize(N + 1);
  for (int i = 0; i < N; ++i) io.atol[i] = rtol * scale[i];
  io.atol[N] = rtol * 1e5;
  auto integ = OdeIntegrator::Create(N + 1, rhs, jac, io);
  if (!integ.ok()) return integ.status();
  double range = 0.0;
  for (int j = 0; j < s.arcs(); ++j) {
    Eigen::VectorXd y0(N + 1), y1;
    y0.template head<N>() = s.nodes[j];
    if (j == 0) y0.template head<n>() = x0;
    y0[N] = 0.0;
    absl::Status st = (*integ)->Integrate(s.node_times_s[j], y0, s.node_times_s[j + 1], &y1);
    if (!st.ok()) return st;
    range += y1[N];
  }
  return range;
}

}  // namespace

absl::StatusOr<double> RangeAlong(const StateEulerSystem& sys, const ShootingSolution& s,
                                  const Eigen::Vector3d& x0, double rtol, const Vec6& scale) {
  return RangeAlongT(sys, s, x0, rtol, scale);
}

absl::StatusOr<double> RangeAlong(const VariableMassSystem& sys, const ShootingSolution8& s,
                                  const Eigen::Vector4d& x0, double rtol, const Vec8& scale) {
  return RangeAlongT(sys, s, x0, rtol, scale);
}

const char* PerturbationName(Perturbation p) {
  switch (p) {
    case Perturbation::kCenter: return "center";
    case Perturbation::kPlusH: return "plus_h";
    case Perturbation::kMinusH: return "minus_h";
    case Perturbation::kPlusGamma: return "plus_gamma";
    case Perturbation::kMinusGamma: return "minus_gamma";
  }
  return "unknown";
}

absl::Status ValidateOptions(const ProblemOptions& o) {
  if (!std::isfinite(o.final_time_s) || o.final_time_s < 0.0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "final_time_s = %g: must be > 0 (or omitted to choose it from the final load factor)",
        o.final_time_s));
  }
  if (o.grid_points < 0 || o.grid_points == 1 || o.grid_points > 2000) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "grid_points = %d: must be between 2 and 2000 (or 0: error-controlled grid)",
        o.grid_points));
  }
  // Issue 15: the error-controlled grid's options.
  if (o.max_grid_points < kInitialIntervals + 1 || o.max_grid_points > 2000) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "max_grid_points = %d: must be between %d and 2000", o.max_grid_points,
        kInitialIntervals + 1));
  }
  if (absl::Status st = ValidateTableTolerance(o.table_tolerance); !st.ok()) return st;
  if (!std::isfinite(o.delta_h_ft) || o.delta_h_ft <= 0.0 || o.delta_h_ft > 1000.0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("delta_h_ft = %g: must be > 0 and <= 1000 ft", o.delta_h_ft));
  }
  if (!std::isfinite(o.delta_gamma_rad) || o.delta_gamma_rad <= 0.0 || o.delta_gamma_rad > 0.1) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "delta_gamma_rad = %g: must be > 0 and <= 0.1 rad", o.delta_gamma_rad));
  }
  if (!std::isfinite(o.integration_rtol) || o.integration_rtol < 1e-14 ||
      o.integration_rtol > 1e-6) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "integration_rtol = %g: must be in [1e-14, 1e-6]", o.integration_rtol));
  }
  if (o.heading_to_go_deg.size() != 1 || o.heading_to_go_deg[0] != 0.0) {
    return absl::InvalidArgumentError(
        "heading_to_go_deg: only the symmetric-flight grid {0} is implemented");
  }
  return absl::OkStatus();
}

namespace {

// What the tasks need of a converged nominal of either system, into `out`:
// its range, its arcs' transition matrices, and the grid (grid points,
// states, table end; the Hamiltonian drift along every integration step).
template <class System>
absl::Status CompleteNominal(const System& sys, const ShootingSolutionT<System::kDim>& solution,
                             const ShootingProblemT<System::kStates>& problem,
                             const Eigen::Matrix<double, System::kDim, 1>& scale,
                             double liftoff_energy_ft, const ProblemOptions& options,
                             int threads, NominalResult* out,
                             std::vector<typename ShootingSolverT<System>::Mat>* transitions,
                             std::vector<typename ShootingSolverT<System>::Vec>* grid_states) {
  using Vec = typename ShootingSolverT<System>::Vec;
  typename ShootingSolverT<System>::Options so;
  so.rtol = options.integration_rtol;
  so.scale = scale;
  so.threads = threads;
  auto solver_or = ShootingSolverT<System>::Create(sys, so);
  if (!solver_or.ok()) return solver_or.status();
  ShootingSolverT<System>& solver = **solver_or;
  auto range = RangeAlongT(sys, solution, problem.x0, options.integration_rtol, scale);
  if (!range.ok()) return range.status();
  out->range_ft = *range;
  // Already one per arc (a stored nominal's, ReuseNominal): what
  // ArcTransitions would give, CVODES being deterministic.
  if (static_cast<int>(transitions->size()) != solution.arcs()) {
    if (absl::Status st = solver.ArcTransitions(problem, solution, transitions); !st.ok()) {
      return st;
    }
  }
  const DashPoint& dash = out->dash;
  // Energy along the nominal: the table ends where energy stops rising, or at
  // the start of the last arc, whichever comes first (report §2.8.2).
  std::vector<std::pair<double, Vec>> samples;
  if (absl::Status st = solver.Trajectory(solution, &samples); !st.ok()) return st;
  double hmax = 0.0;
  for (const auto& [t, y] : samples) {
    hmax = std::max(hmax, std::abs(sys.Hamiltonian(y) - sys.Hamiltonian(samples[0].second)));
  }
  out->hamiltonian_drift = std::max(
      out->hamiltonian_drift, hmax / std::max(1.0, std::abs(sys.Hamiltonian(samples[0].second))));
  // Energy-to-go is a valid index while energy rises and stays below E_d.
  // The table ends kTableEndMarginS before that limit (report §2.8.2 ended
  // at the start of its last panel, 12 s before t_f), at most at
  // kMinEnergyToGoFt.
  size_t mono_end = samples.size() - 1;
  for (size_t k = 1; k < samples.size(); ++k) {
    if (!(samples[k].second[kEnergy] > samples[k - 1].second[kEnergy]) ||
        samples[k].second[kEnergy] >= dash.energy_ft) {
      mono_end = k - 1;
      break;
    }
  }
  const double t_limit = samples[mono_end].first;
  if (mono_end + 1 < samples.size()) {
    out->table_end_reason = samples[mono_end + 1].second[kEnergy] >= dash.energy_ft
                               ? absl::StrFormat("energy reaches E_d at t = %.3f s (overshoot)",
                                                 t_limit)
                               : absl::StrFormat("energy stops rising at t = %.3f s", t_limit);
  } else {
    out->table_end_reason = "energy rises monotonically to the final time";
  }
  double t_end = std::max(0.0, t_limit - kTableEndMarginS);
  auto y_end = solver.StateAt(solution, t_end);
  if (!y_end.ok()) return y_end.status();
  const double e_d = dash.energy_ft;
  const double delta_max = e_d - liftoff_energy_ft;
  double delta_min = e_d - (*y_end)[kEnergy];
  if (delta_min < kMinEnergyToGoFt) {
    delta_min = kMinEnergyToGoFt;
    out->table_end_reason += absl::StrFormat("; table ends at energy-to-go %.3g ft", delta_min);
  } else {
    out->table_end_reason += absl::StrFormat("; table ends %.1f s earlier, t = %.3f s",
                                            kTableEndMarginS, t_end);
  }
  if (!(delta_min > 0.0) || !(delta_min < delta_max)) {
    return absl::InternalError(absl::StrFormat(
        "nominal: no valid energy-to-go range (end %.6g ft, start %.6g ft): %s", delta_min,
        delta_max, out->table_end_reason));
  }
  out->table_end_energy_to_go_ft = delta_min;
  // ---- Issue 15 hook: the error-controlled grid (grid_refinement.h).
  if (options.grid_points == 0) {
    return ChooseRefinedGrid(sys, solution, problem.x0, *transitions, so, samples, mono_end, e_d,
                             delta_min, delta_max, options.table_tolerance,
                             options.max_grid_points, &out->grid, grid_states, &out->energy_grid);
  }
  out->energy_grid = EnergyGridReport();
  out->energy_grid.points = options.grid_points;
  // ---- End of the issue 15 hook.
  // Grid uniform in ln(energy-to-go); times by Newton on E(t) = E_k.
  const int n = options.grid_points;
  double t_prev = 0.0;
  size_t k_sample = 0;
  for (int k = 0; k < n; ++k) {
    const double s = std::log(delta_max) + (std::log(delta_min) - std::log(delta_max)) * k / (n - 1);
    const double e_k = (k == 0) ? liftoff_energy_ft : e_d - std::exp(s);
    double t = (k == 0) ? 0.0 : t_prev;
    Vec y = solution.nodes[0];
    y.template head<System::kStates>() = problem.x0;
    if (k > 0) {
      while (k_sample + 1 <= mono_end && samples[k_sample + 1].second[kEnergy] < e_k) ++k_sample;
      // Linear guess inside the bracketing step, then Newton with E' = V (T - D)/W.
      const auto& a = samples[k_sample];
      const auto& b = samples[std::min(k_sample + 1, mono_end)];
      t = a.first;
      if (b.second[kEnergy] > a.second[kEnergy]) {
        t += (b.first - a.first) * (e_k - a.second[kEnergy]) /
             (b.second[kEnergy] - a.second[kEnergy]);
      }
      for (int it = 0; it < 20; ++it) {
        auto yt = solver.StateAt(solution, t);
        if (!yt.ok()) return yt.status();
        y = *yt;
        const double edot = sys.Rhs(y)[kEnergy];
        const double dt = (e_k - y[kEnergy]) / edot;
        t += dt;
        if (std::abs(dt) < 1e-12 * std::max(1.0, t)) {
          auto yf = solver.StateAt(solution, t);
          if (!yf.ok()) return yf.status();
          y = *yf;
          break;
        }
      }
    }
    t_prev = t;
    GridPoint g;
    g.index = k;
    g.energy_ft = y[kEnergy];
    g.energy_to_go_ft = e_d - y[kEnergy];
    g.time_s = t;
    g.h_ft = y[kAltitude];
    g.gamma_rad = y[kPathAngle];
    g.cl = sys.Cl(y);
    out->grid.push_back(g);
    grid_states->push_back(y);
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateOptionsFor(const Aircraft& aircraft, const ProblemOptions& options) {
  if (absl::Status st = ValidateOptions(options); !st.ok()) return st;
  if (options.variable_mass && !(aircraft.specific_impulse_s() > 0.0)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "variable_mass: aircraft '%s' has no specific_impulse_s (needed for dW/dt = -T/Isp)",
        aircraft.name()));
  }
  return absl::OkStatus();
}

absl::StatusOr<NominalResult> SolveNominal(const Aircraft& aircraft, const ProblemOptions& options,
                                           const ProgressFn& progress, int threads) {
  if (absl::Status st = ValidateOptionsFor(aircraft, options); !st.ok()) return st;
  threads = std::clamp(threads, 1, kMaxShootingThreads);
  const auto start = std::chrono::steady_clock::now();
  auto dash = FindDashPoint(aircraft);
  if (!dash.ok()) return dash.status();
  NominalOptions no;
  no.rtol = options.integration_rtol;
  no.fixed_final_time_s = options.final_time_s;
  no.threads = threads;
  auto path = ComputeNominalForAircraft(aircraft, no, progress);
  if (!path.ok()) return path.status();
  NominalResult out;
  out.dash = *dash;
  out.initial_weight_lbf = aircraft.weight_lbf();
  out.final_weight_lbf = aircraft.weight_lbf();
  out.statistics = path->statistics;
  if (options.variable_mass) {
    auto mass = ComputeVariableMassNominal(aircraft, *path, options.integration_rtol, threads);
    if (!mass.ok()) return mass.status();
    out.variable_mass = true;
    out.dash = mass->dash;  // of the arriving aircraft (mass_nominal.h step 3)
    out.liftoff_energy_ft = mass->liftoff_energy_ft;
    out.final_time_s = mass->final_time_s;
    out.final_load_factor = mass->final_load_factor;
    out.final_weight_lbf = mass->final_weight_lbf;
    out.hamiltonian_drift = mass->report.hamiltonian_drift;
    out.mass_solution = mass->solution;
    out.statistics.solves += mass->statistics.solves;
    out.statistics.newton_iterations.insert(out.statistics.newton_iterations.end(),
                                            mass->statistics.newton_iterations.begin(),
                                            mass->statistics.newton_iterations.end());
    if (absl::Status st = CompleteNominal(
            VariableMassSystem(aircraft), mass->solution, mass->problem,
            MassShootingScale(out.dash, aircraft.weight_lbf()), mass->liftoff_energy_ft, options,
            threads, &out, &out.mass_arc_transitions, &out.mass_grid_states);
        !st.ok()) {
      return st;
    }
  } else {
    out.liftoff_energy_ft = path->liftoff_energy_ft;
    out.final_time_s = path->final_time_s;
    out.final_load_factor = path->final_load_factor;
    out.hamiltonian_drift = path->report.hamiltonian_drift;
    out.solution = path->solution;
    if (absl::Status st = CompleteNominal(StateEulerSystem(aircraft), path->solution,
                                          path->problem, ShootingScale(*dash),
                                          path->liftoff_energy_ft, options, threads, &out,
                                          &out.arc_transitions, &out.grid_states);
        !st.ok()) {
      return st;
    }
  }
  out.statistics.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

bool SameNominalProblem(const ProblemOptions& a, const ProblemOptions& b) {
  return a.integration_rtol == b.integration_rtol && a.final_time_s == b.final_time_s &&
         a.variable_mass == b.variable_mass;
}

std::string NominalProblemKey(const ProblemOptions& options) {
  // +0.0 for -0.0: they compare equal but print differently.
  return absl::StrFormat("integration_rtol=%a;final_time_s=%a;variable_mass=%d",
                         options.integration_rtol + 0.0, options.final_time_s + 0.0,
                         options.variable_mass ? 1 : 0);
}

namespace {

// ReuseNominal's check: the stored path's shooting residual for this
// aircraft, integrated as the solve that produced it integrated it (with the
// sensitivities in the error test: a plain integration at the same rtol
// leaves residuals near 5e-9 on the long arcs, measured on the F-4, against
// 1e-11 to 2e-10 this way).
template <class System>
absl::Status CheckStoredPath(const System& sys, const ShootingSolutionT<System::kDim>& solution,
                             const ShootingProblemT<System::kStates>& problem,
                             const Eigen::Matrix<double, System::kDim, 1>& scale,
                             const ProblemOptions& options, int threads) {
  typename ShootingSolverT<System>::Options so;
  so.rtol = options.integration_rtol;
  so.scale = scale;
  so.threads = threads;
  so.max_iterations = 0;
  so.tolerance = kReuseResidualTolerance;
  auto solver = ShootingSolverT<System>::Create(sys, so);
  if (!solver.ok()) return solver.status();
  ShootingSolutionT<System::kDim> copy = solution;
  const SolveReport r = (*solver)->Solve(problem, &copy);
  if (!r.converged()) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "stored nominal: shooting residual %.3e for this aircraft and options (accepted up to "
        "%.1e; worst node %d): not this problem's nominal (%s)",
        r.residual_norm, kReuseResidualTolerance, r.worst_node, r.message));
  }
  return absl::OkStatus();
}

// The stored path checked (CheckStoredPath), copied into `out` and completed
// for this job's grid with its stored transition matrices.
template <class System>
absl::Status ReusePath(const System& sys, const ShootingSolutionT<System::kDim>& stored,
                       const std::vector<typename ShootingSolverT<System>::Mat>& transitions,
                       const ShootingProblemT<System::kStates>& problem,
                       const Eigen::Matrix<double, System::kDim, 1>& scale,
                       const ProblemOptions& options, int threads, NominalResult* out,
                       ShootingSolutionT<System::kDim>* solution,
                       std::vector<typename ShootingSolverT<System>::Mat>* out_transitions,
                       std::vector<typename ShootingSolverT<System>::Vec>* grid_states) {
  if (absl::Status st = CheckStoredPath(sys, stored, problem, scale, options, threads); !st.ok()) {
    return st;
  }
  *solution = stored;
  *out_transitions = transitions;
  return CompleteNominal(sys, *solution, problem, scale, problem.x0[0], options, threads, out,
                         out_transitions, grid_states);
}

}  // namespace

absl::StatusOr<NominalResult> ReuseNominal(const Aircraft& aircraft, const ProblemOptions& options,
                                           const ProblemOptions& earlier_options,
                                           const NominalResult& earlier,
                                           const std::string& reused_from, int threads) {
  if (absl::Status st = ValidateOptionsFor(aircraft, options); !st.ok()) return st;
  threads = std::clamp(threads, 1, kMaxShootingThreads);
  const auto start = std::chrono::steady_clock::now();
  if (!SameNominalProblem(options, earlier_options)) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "stored nominal: solved with integration_rtol %g, final_time_s %g, variable_mass %d; "
        "this job has %g, %g, %d",
        earlier_options.integration_rtol, earlier_options.final_time_s,
        earlier_options.variable_mass, options.integration_rtol, options.final_time_s,
        options.variable_mass));
  }
  if (earlier.variable_mass != options.variable_mass) {
    return absl::FailedPreconditionError(
        "stored nominal: variable_mass of the result differs from its options");
  }
  const double terrain_ft = aircraft.limits().terrain_altitude_ft;
  NominalResult out;
  out.dash = earlier.dash;
  out.liftoff_energy_ft = earlier.liftoff_energy_ft;
  out.final_time_s = earlier.final_time_s;
  out.final_load_factor = earlier.final_load_factor;
  out.hamiltonian_drift = earlier.hamiltonian_drift;
  out.initial_weight_lbf = earlier.initial_weight_lbf;
  out.final_weight_lbf = earlier.final_weight_lbf;
  out.variable_mass = earlier.variable_mass;
  out.reused_from = reused_from;
  if (options.variable_mass) {
    if (earlier.initial_weight_lbf != aircraft.weight_lbf()) {
      return absl::FailedPreconditionError(absl::StrFormat(
          "stored nominal: initial weight %.3f lbf, the aircraft's is %.3f lbf",
          earlier.initial_weight_lbf, aircraft.weight_lbf()));
    }
    const VariableMassSystem sys(aircraft);
    ShootingProblem8 problem;
    problem.x0 << earlier.liftoff_energy_ft, terrain_ft, 0.0, aircraft.weight_lbf();
    problem.xf << earlier.dash.energy_ft, earlier.dash.altitude_ft, 0.0, 0.0;
    const Vec8 scale = MassShootingScale(earlier.dash, aircraft.weight_lbf());
    if (absl::Status st = ReusePath(sys, earlier.mass_solution, earlier.mass_arc_transitions,
                                    problem, scale, options, threads, &out, &out.mass_solution,
                                    &out.mass_arc_transitions, &out.mass_grid_states);
        !st.ok()) {
      return st;
    }
  } else {
    const StateEulerSystem sys(aircraft);
    ShootingProblem problem;
    problem.x0 << earlier.liftoff_energy_ft, terrain_ft, 0.0;
    problem.xf << earlier.dash.energy_ft, earlier.dash.altitude_ft, 0.0;
    const Vec6 scale = ShootingScale(earlier.dash);
    if (absl::Status st = ReusePath(sys, earlier.solution, earlier.arc_transitions, problem,
                                    scale, options, threads, &out, &out.solution,
                                    &out.arc_transitions, &out.grid_states);
        !st.ok()) {
      return st;
    }
  }
  out.statistics.solves = 0;
  out.statistics.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

std::vector<NeighborTask> PlanNeighborTasks(const NominalResult& nominal) {
  std::vector<NeighborTask> tasks;
  for (const GridPoint& g : nominal.grid) {
    for (int p = 0; p <= static_cast<int>(Perturbation::kMinusGamma); ++p) {
      tasks.push_back({g.index, static_cast<Perturbation>(p)});
    }
  }
  return tasks;
}

namespace {

constexpr char kStrategyNewton[] = "newton";
constexpr char kStrategyChord[] = "chord";
constexpr char kStrategyContinuation[] = "perturbation_continuation";
constexpr char kStrategyDenseMesh[] = "dense_mesh_continuation";
constexpr double kFirstContinuationStep = 0.25;   // attempt 2, of the perturbation
constexpr double kDenseMeshFirstStep = 0.125;     // attempt 3
constexpr int kDenseMeshIterationFactor = 2;      // attempt 3: iterations per solve
constexpr int kFastSolveIterations = 4;           // a step solved this fast grows
constexpr double kStepGrowth = 1.5;

// Adds the cost of `r` (iterations, wall time, evaluations) to `total` and
// takes its outcome (termination, message, residuals, worst node, drift).
void Accumulate(const SolveReport& r, SolveReport* total) {
  const int iterations = total->iterations + r.iterations;
  const double wall = total->wall_s + r.wall_s;
  const long rhs = total->rhs_evaluations + r.rhs_evaluations;
  const long jac = total->jacobian_evaluations + r.jacobian_evaluations;
  const long steps = total->integration_steps + r.integration_steps;
  *total = r;
  total->iterations = iterations;
  total->wall_s = wall;
  total->rhs_evaluations = rhs;
  total->jacobian_evaluations = jac;
  total->integration_steps = steps;
}

template <int N>
struct ContinuationResult {
  NeighborAttempt attempt;
  ShootingSolutionT<N> reached;  // converged at attempt.fraction_reached (or the start)
  ShootingSolutionT<N> last;     // last iterate of the last solve
};

// Continuation in the perturbation: solves centre.x0 + s * delta for s rising
// from `start_fraction` (where `start` solves it) to 1, each solve
// warm-started from the last converged one; a failed step is halved, a step
// solved in <= kFastSolveIterations iterations grows by kStepGrowth.
template <class System, int N = System::kDim, int n = System::kStates>
ContinuationResult<N> ContinuePerturbation(ShootingSolverT<System>& solver,
                                           const ShootingProblemT<n>& centre,
                                           const Eigen::Matrix<double, n, 1>& delta,
                                           const ShootingSolutionT<N>& start,
                                           double start_fraction, double first_step,
                                           const std::string& strategy) {
  ContinuationResult<N> out;
  out.attempt.strategy = strategy;
  out.attempt.fraction_reached = start_fraction;
  out.reached = start;
  out.last = start;
  double s = start_fraction;
  double step = first_step;
  double last_fraction = s;
  SolveReport total;
  SolveReport last_solve;
  while (s < 1.0 && out.attempt.solves < kMaxContinuationSolves && step >= kMinContinuationStep) {
    const double target = std::min(1.0, s + step);
    ShootingProblemT<n> problem = centre;
    problem.x0 = centre.x0 + target * delta;
    ShootingSolutionT<N> trial = out.reached;
    const SolveReport r = solver.Solve(problem, &trial);
    ++out.attempt.solves;
    Accumulate(r, &total);
    last_solve = r;
    last_fraction = target;
    out.last = trial;
    if (r.converged()) {
      s = target;
      out.reached = std::move(trial);
      if (r.iterations <= kFastSolveIterations) step *= kStepGrowth;
    } else {
      step *= 0.5;
    }
  }
  out.attempt.fraction_reached = s;
  const std::string last = absl::StrFormat(
      "last solve at fraction %.4g: %s after %d iterations, residual %.3e, worst node %d: %s",
      last_fraction, TerminationName(last_solve.termination), last_solve.iterations,
      last_solve.residual_norm, last_solve.worst_node, last_solve.message);
  if (s >= 1.0) {
    total.message = absl::StrFormat("converged by continuation from fraction %.4g in %d solves; %s",
                                    start_fraction, out.attempt.solves, last);
  } else {
    if (out.attempt.solves == 0) {
      total.termination = Termination::kMaxIterations;
      total.residual_norm = std::numeric_limits<double>::infinity();
    } else if (total.converged()) {
      total.termination = Termination::kMaxIterations;  // solve budget spent before s = 1
    }
    total.message = absl::StrFormat(
        "continuation from fraction %.4g stopped at fraction %.4g of the perturbation after %d "
        "solves (step %.4g, limits: step >= %.4g, %d solves); %s",
        start_fraction, s, out.attempt.solves, step, kMinContinuationStep, kMaxContinuationSolves,
        last);
  }
  out.attempt.report = std::move(total);
  return out;
}

// Node times with every arc of `times` split in two at its midpoint.
std::vector<double> HalvedArcs(const std::vector<double>& times) {
  std::vector<double> out;
  for (size_t j = 0; j + 1 < times.size(); ++j) {
    out.push_back(times[j]);
    out.push_back(0.5 * (times[j] + times[j + 1]));
  }
  out.push_back(times.back());
  return out;
}

}  // namespace

double NeighborWallSeconds(const NeighborResult& result) {
  if (result.wall_s > 0.0) return result.wall_s;
  if (result.attempts.empty()) return result.report.wall_s;
  double wall = 0.0;
  for (const NeighborAttempt& a : result.attempts) wall += a.report.wall_s;
  return wall;
}

namespace {

// The nominal's vectors of one system.
template <class System>
struct NominalOf;
template <>
struct NominalOf<StateEulerSystem> {
  static const ShootingSolution& Solution(const NominalResult& r) { return r.solution; }
  static const std::vector<Vec6>& GridStates(const NominalResult& r) { return r.grid_states; }
  static const std::vector<Mat6>& Transitions(const NominalResult& r) { return r.arc_transitions; }
  static Vec6 Scale(const NominalResult& r) { return ShootingScale(r.dash); }
  static Eigen::Vector3d Final(const NominalResult& r) {
    return Eigen::Vector3d(r.dash.energy_ft, r.dash.altitude_ft, 0.0);
  }
  static ShootingSolution* Out(NeighborResult* r) { return &r->solution; }
};
template <>
struct NominalOf<VariableMassSystem> {
  static const ShootingSolution8& Solution(const NominalResult& r) { return r.mass_solution; }
  static const std::vector<Vec8>& GridStates(const NominalResult& r) { return r.mass_grid_states; }
  static const std::vector<Mat8>& Transitions(const NominalResult& r) {
    return r.mass_arc_transitions;
  }
  static Vec8 Scale(const NominalResult& r) {
    return MassShootingScale(r.dash, r.initial_weight_lbf);
  }
  static Eigen::Vector4d Final(const NominalResult& r) {
    return Eigen::Vector4d(r.dash.energy_ft, r.dash.altitude_ft, 0.0, 0.0);  // lambda_W(t_f) = 0
  }
  static ShootingSolution8* Out(NeighborResult* r) { return &r->mass_solution; }
};

template <class System>
NeighborResult SolveNeighborT(const System& sys, const ProblemOptions& options,
                              const NominalResult& nominal, const NeighborTask& task,
                              const NeighborSolveOptions& solve_options) {
  using Solver = ShootingSolverT<System>;
  using Solution = typename Solver::Solution;
  using Problem = typename Solver::Problem;
  using Vec = typename Solver::Vec;
  using Mat = typename Solver::Mat;
  using Nom = NominalOf<System>;
  constexpr int n = System::kStates;
  const Solution& nominal_solution = Nom::Solution(nominal);
  const auto& grid_states = Nom::GridStates(nominal);
  const auto& transitions = Nom::Transitions(nominal);
  NeighborResult out;
  out.task = task;
  auto fail = [&](std::string message) {
    out.report.termination = Termination::kIntegratorFailure;
    out.report.message = std::move(message);
    return out;
  };
  if (task.grid_index < 0 || task.grid_index >= static_cast<int>(nominal.grid.size()) ||
      grid_states.size() != nominal.grid.size()) {
    return fail(absl::StrFormat("grid index %d outside the nominal's %d grid points",
                                task.grid_index, nominal.grid.size()));
  }
  typename Solver::Options so;
  so.rtol = options.integration_rtol;
  so.scale = Nom::Scale(nominal);
  if (solve_options.max_iterations > 0) so.max_iterations = solve_options.max_iterations;
  so.reuse_jacobian = solve_options.chord;
  auto solver_or = Solver::Create(sys, so);
  if (!solver_or.ok()) return fail(std::string(solver_or.status().message()));
  Solver& solver = **solver_or;
  const GridPoint& g = nominal.grid[task.grid_index];
  const Vec& yk = grid_states[task.grid_index];
  // Warm start: the nominal's tail from t_k.
  Solution tail;
  tail.node_times_s.push_back(0.0);
  tail.nodes.push_back(yk);
  const auto& nt = nominal_solution.node_times_s;
  const double min_arc = 0.25;
  std::vector<int> nominal_node;  // nominal node index of tail nodes 1..N
  for (size_t j = 1; j + 1 < nt.size(); ++j) {
    if (nt[j] - g.time_s < min_arc || nominal.final_time_s - nt[j] < min_arc) continue;
    tail.node_times_s.push_back(nt[j] - g.time_s);
    tail.nodes.push_back(nominal_solution.nodes[j]);
    nominal_node.push_back(static_cast<int>(j));
  }
  tail.node_times_s.push_back(nominal.final_time_s - g.time_s);
  nominal_node.push_back(static_cast<int>(nt.size()) - 1);
  // The tail's arcs after the first are unions of the nominal's arcs, and the
  // system is autonomous: their transition matrices at the tail are products
  // of the nominal's (the first arc starts off the nominal's nodes and is
  // integrated).
  std::vector<Mat> tail_phis;
  if (transitions.size() + 1 == nt.size()) {
    tail_phis.assign(tail.arcs(), Mat::Zero());
    for (int i = 1; i < tail.arcs(); ++i) {
      Mat phi = Mat::Identity();
      for (int j = nominal_node[i - 1]; j < nominal_node[i]; ++j) {
        phi = transitions[j] * phi;
      }
      tail_phis[i] = phi;
    }
  }
  Problem centre;
  centre.x0 = yk.template head<n>();
  centre.xf = Nom::Final(nominal);
  Eigen::Matrix<double, n, 1> delta = Eigen::Matrix<double, n, 1>::Zero();
  switch (task.perturbation) {
    case Perturbation::kCenter: break;
    case Perturbation::kPlusH: delta[1] = options.delta_h_ft; break;
    case Perturbation::kMinusH: delta[1] = -options.delta_h_ft; break;
    case Perturbation::kPlusGamma: delta[2] = options.delta_gamma_rad; break;
    case Perturbation::kMinusGamma: delta[2] = -options.delta_gamma_rad; break;
  }
  Problem problem = centre;
  problem.x0 += delta;
  const int max_attempts = std::clamp(solve_options.max_attempts, 1, kMaxNeighborAttempts);

  // Attempt 1: chord steps (or Newton) from the nominal's tail.
  Solution guess = tail;
  NeighborAttempt first;
  first.strategy = solve_options.chord ? kStrategyChord : kStrategyNewton;
  // The tail's arcs after the first are the converged nominal's: chord steps
  // take their first residual from the first, perturbed arc alone (Newton
  // integrates them all, as it always did).
  first.report = solver.Solve(problem, &guess, tail_phis.empty() ? nullptr : &tail_phis,
                              /*known_arcs_converged=*/solve_options.chord);
  first.solves = 1;
  first.fraction_reached = first.report.converged() ? 1.0 : 0.0;
  out.attempts.push_back(first);
  Solver* final_solver = &solver;
  std::unique_ptr<Solver> dense_solver;
  // Attempts 2 and 3: continuation in the perturbation, then on a denser mesh.
  Solution reached = tail;
  double fraction = 0.0;
  // A kCenter task has no perturbation to continue in: every fraction is the
  // problem of attempt 1, so it goes straight to the denser mesh (one step).
  const bool unperturbed = delta.isZero();
  std::vector<const char*> retries = {kStrategyContinuation, kStrategyDenseMesh};
  if (unperturbed) retries.erase(retries.begin());
  if (static_cast<int>(retries.size()) > max_attempts - 1) retries.resize(max_attempts - 1);
  for (const char* strategy : retries) {
    if (out.attempts.back().report.converged()) break;
    ContinuationResult<System::kDim> c;
    if (std::string(strategy) == kStrategyContinuation) {
      c = ContinuePerturbation(solver, centre, delta, reached, fraction, kFirstContinuationStep,
                               kStrategyContinuation);
    } else {
      typename Solver::Options dense_options = so;
      dense_options.max_iterations = kDenseMeshIterationFactor * so.max_iterations;
      auto dense_or = Solver::Create(sys, dense_options);
      if (!dense_or.ok()) return fail(std::string(dense_or.status().message()));
      dense_solver = std::move(*dense_or);
      Solution start = reached;
      Problem at = centre;
      at.x0 = centre.x0 + fraction * delta;
      start.nodes[0].template head<n>() = at.x0;
      if (absl::Status st = Remesh(*dense_solver, HalvedArcs(start.node_times_s), &start);
          !st.ok()) {
        NeighborAttempt failed;
        failed.strategy = kStrategyDenseMesh;
        failed.report.termination = Termination::kIntegratorFailure;
        failed.report.residual_norm = std::numeric_limits<double>::infinity();
        failed.report.message = absl::StrFormat("remeshing the iterate at fraction %.4g: %s",
                                                fraction, st.message());
        failed.fraction_reached = fraction;
        out.attempts.push_back(std::move(failed));
        break;
      }
      c = ContinuePerturbation(*dense_solver, centre, delta, start, fraction,
                               unperturbed ? 1.0 : kDenseMeshFirstStep, kStrategyDenseMesh);
      final_solver = dense_solver.get();
      c.attempt.report.message =
          absl::StrFormat("%d arcs (each of the %d halved), at most %d iterations per "
                          "solve; %s",
                          start.arcs(), reached.arcs(), dense_options.max_iterations,
                          c.attempt.report.message);
    }
    fraction = c.attempt.fraction_reached;
    reached = c.reached;
    guess = c.attempt.report.converged() ? c.reached : c.last;
    out.attempts.push_back(std::move(c.attempt));
  }
  out.report = out.attempts.back().report;
  *Nom::Out(&out) = guess;
  Vec y0 = guess.nodes[0];
  y0.template head<n>() = problem.x0;
  out.cl0 = sys.Cl(y0);
  if (out.report.converged() && task.perturbation == Perturbation::kCenter) {
    // Converged on the tail's own mesh, the unperturbed solution is the
    // nominal's tail (to the shooting tolerance): its arcs after the first have
    // the nominal's transition matrices, and only the first arc is integrated.
    const bool tail_mesh = final_solver == &solver && !tail_phis.empty() &&
                           guess.arcs() == static_cast<int>(tail_phis.size());
    auto dl = final_solver->CostateSensitivity(problem, guess, tail_mesh ? &tail_phis : nullptr);
    if (!dl.ok()) return fail(std::string(dl.status().message()));
    const Vec grad = sys.ClGradient(y0);
    const Eigen::Matrix<double, n, 1> dcl_dl = grad.template tail<n>();
    out.exact_dcl_dh_per_ft = grad[kAltitude] + dcl_dl.dot(dl->col(1));
    out.exact_dcl_dgamma_per_rad = grad[kPathAngle] + dcl_dl.dot(dl->col(2));
    if constexpr (n == VariableMassSystem::kStates) {
      out.exact_dcl_dw_per_lbf = grad[kMassWeight] + dcl_dl.dot(dl->col(kMassWeight));
    }
  }
  return out;
}

}  // namespace

NeighborResult SolveNeighbor(const Aircraft& aircraft, const ProblemOptions& options,
                             const NominalResult& nominal, const NeighborTask& task,
                             const NeighborSolveOptions& solve_options) {
  const auto start = std::chrono::steady_clock::now();
  auto timed = [&](NeighborResult r) {
    r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return r;
  };
  if (options.variable_mass != nominal.variable_mass) {
    NeighborResult out;
    out.task = task;
    out.report.termination = Termination::kIntegratorFailure;
    out.report.message = absl::StrFormat(
        "options.variable_mass = %s but the nominal was solved %s", 
        options.variable_mass ? "true" : "false",
        nominal.variable_mass ? "with variable mass" : "at constant weight");
    return out;
  }
  if (nominal.variable_mass) {
    const VariableMassSystem sys(aircraft);
    return timed(SolveNeighborT(sys, options, nominal, task, solve_options));
  }
  const StateEulerSystem sys(aircraft);
  return timed(SolveNeighborT(sys, options, nominal, task, solve_options));
}

absl::StatusOr<GainTable> Reduce(const Aircraft& aircraft, const ProblemOptions& options,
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
  // Issue 15 hook: the grid rule, the splines' variable and the
  // interpolation error of these splines at the check points.
  {
    auto grid_record = RecordForTable(nominal.energy_grid, points);
    if (!grid_record.ok()) return grid_record.status();
    meta["energy_grid"] = *grid_record;
  }
  meta["variable_mass"] = nominal.variable_mass;
  meta["initial_weight_lbf"] = nominal.initial_weight_lbf;
  meta["final_weight_lbf"] = nominal.final_weight_lbf;
  if (nominal.variable_mass) {
    // The nominal's weight at each gain point (the weight the gains are for).
    std::vector<double> w;
    for (const Vec8& y : nominal.mass_grid_states) w.push_back(y[kMassWeight]);
    meta["gain_point_weight_lbf"] = w;
    // The exact weight gain at each gain point (implicit-function theorem on
    // the centre task, like exact_dcl_dh_per_ft): for a weight off the
    // nominal's, dC_L = dC_L/dW (W - W*).
    std::vector<double> gw;
    for (int k = 0; k < n; ++k) gw.push_back(by_point[k][0]->exact_dcl_dw_per_lbf);
    meta["gain_point_exact_dcl_dw_per_lbf"] = gw;
  }
  meta["nominal"] = {{"solution", nominal.variable_mass ? ToJson(nominal.mass_solution)
                                                        : ToJson(nominal.solution)},
                     {"solves", nominal.statistics.solves},
                     {"wall_s", nominal.statistics.wall_s},
                     {"reused_from", nominal.reused_from}};
  meta["solves"] = {{"count", static_cast<int>(iterations.size())},
                    {"newton_iterations_median", Median(iterations)},
                    {"wall_s", wall},
                    {"neighbor_tasks", static_cast<int>(results.size())}};
  return GainTable::Create(nominal.dash, std::move(points), std::move(meta));
}

absl::StatusOr<GainTable> RunLocal(const Aircraft& aircraft, const ProblemOptions& options,
                                   int threads, const ProgressFn& progress) {
  const auto start = std::chrono::steady_clock::now();
  auto nominal = SolveNominal(aircraft, options, progress, std::max(1, threads));
  if (!nominal.ok()) return nominal.status();
  const std::vector<NeighborTask> tasks = PlanNeighborTasks(*nominal);
  std::vector<NeighborResult> results(tasks.size());
  std::atomic<size_t> next{0};
  std::atomic<size_t> done{0};
  std::mutex progress_mutex;
  auto worker = [&]() {
    for (size_t i = next++; i < tasks.size(); i = next++) {
      results[i] = SolveNeighbor(aircraft, options, *nominal, tasks[i]);
      const size_t d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress("neighbors", static_cast<double>(d) / tasks.size());
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::max(1, threads); ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  auto table = Reduce(aircraft, options, *nominal, results);
  if (!table.ok()) return table.status();
  nlohmann::json meta = table->metadata();
  meta["solves"]["wall_s"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return GainTable::Create(table->dash(), table->points(), meta);
}

// ---- JSON.

nlohmann::json ToJson(const SolveReport& r) {
  return {{"termination", TerminationName(r.termination)},
          {"message", r.message},
          {"iterations", r.iterations},
          {"residual_norm", r.residual_norm},
          {"residual_history", r.residual_history},
          {"worst_node", r.worst_node},
          {"hamiltonian_drift", r.hamiltonian_drift},
          {"wall_s", r.wall_s},
          {"rhs_evaluations", r.rhs_evaluations},
          {"jacobian_evaluations", r.jacobian_evaluations},
          {"integration_steps", r.integration_steps}};
}

nlohmann::json ToJson(const ShootingSolution& s) { return SolutionToJson<6>(s); }
nlohmann::json ToJson(const ShootingSolution8& s) { return SolutionToJson<8>(s); }

absl::StatusOr<ShootingSolution> ShootingSolutionFromJson(const nlohmann::json& j) {
  return SolutionFromJson<6>(j);
}
absl::StatusOr<ShootingSolution8> MassShootingSolutionFromJson(const nlohmann::json& j) {
  return SolutionFromJson<8>(j);
}

nlohmann::json ToJson(const ProblemOptions& o) {
  return {{"final_time_s", o.final_time_s},
          {"grid_points", o.grid_points},
          {"grid_rule", o.grid_points > 0 ? "fixed" : "tolerance"},  // issue 15
          {"table_tolerance", ToJson(o.table_tolerance)},
          {"max_grid_points", o.max_grid_points},
          {"delta_h_ft", o.delta_h_ft},
          {"delta_gamma_rad", o.delta_gamma_rad},
          {"integration_rtol", o.integration_rtol},
          {"heading_to_go_deg", o.heading_to_go_deg},
          {"variable_mass", o.variable_mass},
          {"reuse_nominal", o.reuse_nominal}};
}

absl::StatusOr<ProblemOptions> ProblemOptionsFromJson(const nlohmann::json& j) {
  try {
    ProblemOptions o;
    o.final_time_s = j.value("final_time_s", 0.0);
    o.grid_points = j.value("grid_points", 40);  // documents before issue 15: fixed, 40
    if (j.contains("table_tolerance")) {
      auto tol = TableToleranceFromJson(j.at("table_tolerance"));
      if (!tol.ok()) return tol.status();
      o.table_tolerance = *tol;
    }
    o.max_grid_points = j.value("max_grid_points", kDefaultMaxGridPoints);
    o.delta_h_ft = j.value("delta_h_ft", 0.05);
    o.delta_gamma_rad = j.value("delta_gamma_rad", 1e-7);
    o.integration_rtol = j.value("integration_rtol", 1e-11);
    o.heading_to_go_deg = j.value("heading_to_go_deg", std::vector<double>{0.0});
    o.variable_mass = j.value("variable_mass", false);
    o.reuse_nominal = j.value("reuse_nominal", true);
    if (absl::Status st = ValidateOptions(o); !st.ok()) return st;
    return o;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("options: %s", e.what()));
  }
}

nlohmann::json ToJson(const NominalResult& n) {
  nlohmann::json grid = nlohmann::json::array();
  for (size_t k = 0; k < n.grid.size(); ++k) {
    nlohmann::json g = GridPointToJson(n.grid[k]);
    g["state"] = n.variable_mass ? VecToJson<8>(n.mass_grid_states[k])
                                 : Vec6ToJson(n.grid_states[k]);
    grid.push_back(g);
  }
  const nlohmann::json transitions = n.variable_mass ? MatricesToJson<8>(n.mass_arc_transitions)
                                                     : MatricesToJson<6>(n.arc_transitions);
  return {{"dash", DashPointToJson(n.dash)},
          {"variable_mass", n.variable_mass},
          {"initial_weight_lbf", n.initial_weight_lbf},
          {"final_weight_lbf", n.final_weight_lbf},
          {"liftoff_energy_ft", n.liftoff_energy_ft},
          {"final_time_s", n.final_time_s},
          {"final_load_factor", n.final_load_factor},
          {"range_ft", n.range_ft},
          {"hamiltonian_drift", n.hamiltonian_drift},
          {"table_end_energy_to_go_ft", n.table_end_energy_to_go_ft},
          {"table_end_reason", n.table_end_reason},
          {"solution", n.variable_mass ? ToJson(n.mass_solution) : ToJson(n.solution)},
          {"arc_transitions", transitions},
          {"grid", grid},
          {"energy_grid", ToJson(n.energy_grid)},  // issue 15
          {"reused_from", n.reused_from},
          {"statistics",
           {{"solves", n.statistics.solves},
            {"newton_iterations", n.statistics.newton_iterations},
            {"wall_s", n.statistics.wall_s}}}};
}

absl::StatusOr<NominalResult> NominalResultFromJson(const nlohmann::json& j) {
  try {
    NominalResult n;
    auto dash = DashPointFromJson(j.at("dash"));
    if (!dash.ok()) return dash.status();
    n.dash = *dash;
    n.liftoff_energy_ft = j.at("liftoff_energy_ft").get<double>();
    n.final_time_s = j.at("final_time_s").get<double>();
    n.final_load_factor = j.at("final_load_factor").get<double>();
    n.range_ft = j.at("range_ft").get<double>();
    n.hamiltonian_drift = j.at("hamiltonian_drift").get<double>();
    n.table_end_energy_to_go_ft = j.at("table_end_energy_to_go_ft").get<double>();
    n.table_end_reason = j.at("table_end_reason").get<std::string>();
    // Written before variable mass existed: constant weight.
    n.variable_mass = j.value("variable_mass", false);
    n.initial_weight_lbf = j.value("initial_weight_lbf", 0.0);
    n.final_weight_lbf = j.value("final_weight_lbf", n.initial_weight_lbf);
    if (n.variable_mass) {
      if (!(n.initial_weight_lbf > 0.0)) {
        throw std::runtime_error("initial_weight_lbf: must be > 0 with variable_mass");
      }
      auto s = MassShootingSolutionFromJson(j.at("solution"));
      if (!s.ok()) return s.status();
      n.mass_solution = *s;
    } else {
      auto s = ShootingSolutionFromJson(j.at("solution"));
      if (!s.ok()) return s.status();
      n.solution = *s;
    }
    for (const auto& g : j.at("grid")) {
      n.grid.push_back(GridPointFromJsonOrThrow(g));
      if (n.variable_mass) {
        n.mass_grid_states.push_back(VecFromJson<8>(g.at("state")));
      } else {
        n.grid_states.push_back(Vec6FromJson(g.at("state")));
      }
    }
    if (j.contains("arc_transitions")) {
      if (n.variable_mass) {
        n.mass_arc_transitions =
            MatricesFromJson<8>(j.at("arc_transitions"), n.mass_solution.arcs(), "arc_transitions");
      } else {
        n.arc_transitions =
            MatricesFromJson<6>(j.at("arc_transitions"), n.solution.arcs(), "arc_transitions");
      }
    }
    n.reused_from = j.value("reused_from", std::string());
    if (j.contains("energy_grid")) {  // issue 15; before it, a fixed grid
      auto eg = EnergyGridReportFromJson(j.at("energy_grid"));
      if (!eg.ok()) return eg.status();
      n.energy_grid = *eg;
    } else {
      n.energy_grid.points = static_cast<int>(n.grid.size());
    }
    const auto& st = j.at("statistics");
    n.statistics.solves = st.value("solves", 0);
    n.statistics.newton_iterations = st.value("newton_iterations", std::vector<int>());
    n.statistics.wall_s = st.value("wall_s", 0.0);
    return n;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("nominal result: %s", e.what()));
  }
}

nlohmann::json ToJson(const NeighborTask& t) {
  return {{"grid_index", t.grid_index},
          {"perturbation", PerturbationName(t.perturbation)}};
}

absl::StatusOr<NeighborTask> NeighborTaskFromJson(const nlohmann::json& j) {
  try {
    NeighborTask t;
    t.grid_index = j.at("grid_index").get<int>();
    const std::string p = j.at("perturbation").get<std::string>();
    for (int k = 0; k <= 4; ++k) {
      if (p == PerturbationName(static_cast<Perturbation>(k))) {
        t.perturbation = static_cast<Perturbation>(k);
        return t;
      }
    }
    return absl::InvalidArgumentError(absl::StrFormat("task: unknown perturbation '%s'", p));
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("task: %s", e.what()));
  }
}

nlohmann::json ToJson(const NeighborResult& r) {
  nlohmann::json attempts = nlohmann::json::array();
  for (const NeighborAttempt& a : r.attempts) {
    attempts.push_back({{"strategy", a.strategy},
                        {"solves", a.solves},
                        {"fraction_reached", a.fraction_reached},
                        {"report", ToJson(a.report)}});
  }
  return {{"task", ToJson(r.task)},
          {"report", ToJson(r.report)},
          {"attempts", attempts},
          {"solution", r.mass_solution.node_times_s.empty() ? ToJson(r.solution)
                                                            : ToJson(r.mass_solution)},
          {"cl0", r.cl0},
          {"wall_s", r.wall_s},
          {"exact_dcl_dh_per_ft", r.exact_dcl_dh_per_ft},
          {"exact_dcl_dgamma_per_rad", r.exact_dcl_dgamma_per_rad},
          {"exact_dcl_dw_per_lbf", r.exact_dcl_dw_per_lbf}};
}

absl::StatusOr<NeighborResult> NeighborResultFromJson(const nlohmann::json& j) {
  try {
    NeighborResult r;
    auto t = NeighborTaskFromJson(j.at("task"));
    if (!t.ok()) return t.status();
    r.task = *t;
    r.report = SolveReportFromJson(j.at("report"));
    if (j.contains("attempts")) {
      for (const auto& a : j.at("attempts")) {
        NeighborAttempt attempt;
        attempt.strategy = a.at("strategy").get<std::string>();
        attempt.solves = a.value("solves", 1);
        attempt.fraction_reached = a.value("fraction_reached", 0.0);
        attempt.report = SolveReportFromJson(a.at("report"));
        r.attempts.push_back(std::move(attempt));
      }
    } else {
      // Written before the retry ladder: one Newton solve, the report's.
      NeighborAttempt attempt;
      attempt.strategy = kStrategyNewton;
      attempt.solves = 1;
      attempt.fraction_reached = r.report.converged() ? 1.0 : 0.0;
      attempt.report = r.report;
      r.attempts.push_back(std::move(attempt));
    }
    // The solution's vectors say which system solved it (6 or 8 components).
    const nlohmann::json& sj = j.at("solution");
    const bool mass = sj.contains("nodes") && sj.at("nodes").is_array() &&
                      !sj.at("nodes").empty() && sj.at("nodes").at(0).is_array() &&
                      sj.at("nodes").at(0).size() == 8;
    if (mass) {
      auto s = MassShootingSolutionFromJson(sj);
      if (!s.ok()) return s.status();
      r.mass_solution = *s;
    } else {
      auto s = ShootingSolutionFromJson(sj);
      if (!s.ok()) return s.status();
      r.solution = *s;
    }
    r.cl0 = j.at("cl0").get<double>();
    r.wall_s = j.value("wall_s", 0.0);
    if (!(r.wall_s >= 0.0) || !std::isfinite(r.wall_s)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("task result: wall_s = %g: must be a finite time >= 0 s", r.wall_s));
    }
    r.exact_dcl_dh_per_ft = j.value("exact_dcl_dh_per_ft", 0.0);
    r.exact_dcl_dgamma_per_rad = j.value("exact_dcl_dgamma_per_rad", 0.0);
    r.exact_dcl_dw_per_lbf = j.value("exact_dcl_dw_per_lbf", 0.0);
    return r;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("task result: %s", e.what()));
  }
}

}  // namespace gtgen::core
