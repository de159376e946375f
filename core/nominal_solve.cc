#include "core/nominal_solve.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <type_traits>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/energy_grid.h"
#include "core/integrator.h"
#include "core/mass_nominal.h"
#include "core/nominal.h"

namespace gtgen::core {

template <class System>
absl::StatusOr<double> RangeAlong(const System& sys, const ShootingSolutionT<System::kDim>& s,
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


namespace {

// What the tasks need of a converged nominal path of `System`, into `out`:
// the path itself, its range, its arcs' transition matrices (`transitions`:
// already one per arc for a stored nominal, then taken as they are, CVODES
// being deterministic), the Hamiltonian drift along every integration step,
// and the energy grid.
template <class System>
absl::Status CompleteNominal(const System& sys, const ShootingSolutionT<System::kDim>& solution,
                             const ShootingProblemT<System::kStates>& problem,
                             const Eigen::Matrix<double, System::kDim, 1>& scale,
                             double liftoff_energy_ft, const ProblemOptions& options,
                             int threads,
                             std::vector<typename ShootingSolverT<System>::Mat> transitions,
                             NominalResult* out) {
  using Vec = typename ShootingSolverT<System>::Vec;
  typename ShootingSolverT<System>::Options so;
  so.rtol = options.integration_rtol;
  so.scale = scale;
  so.threads = threads;
  auto solver_or = ShootingSolverT<System>::Create(sys, so);
  if (!solver_or.ok()) return solver_or.status();
  ShootingSolverT<System>& solver = **solver_or;
  auto range = RangeAlong(sys, solution, problem.x0, options.integration_rtol, scale);
  if (!range.ok()) return range.status();
  out->range_ft = *range;
  if (static_cast<int>(transitions.size()) != solution.arcs()) {
    if (absl::Status st = solver.ArcTransitions(problem, solution, &transitions); !st.ok()) {
      return st;
    }
  }
  std::vector<std::pair<double, Vec>> samples;
  if (absl::Status st = solver.Trajectory(solution, &samples); !st.ok()) return st;
  double hmax = 0.0;
  for (const auto& [t, y] : samples) {
    hmax = std::max(hmax, std::abs(sys.Hamiltonian(y) - sys.Hamiltonian(samples[0].second)));
  }
  out->hamiltonian_drift = std::max(
      out->hamiltonian_drift, hmax / std::max(1.0, std::abs(sys.Hamiltonian(samples[0].second))));
  auto grid = PlaceEnergyGrid(sys, solver, solution, transitions, samples, problem.x0,
                              liftoff_energy_ft, out->dash.energy_ft, options);
  if (!grid.ok()) return grid.status();
  out->table_end_energy_to_go_ft = grid->table_end_energy_to_go_ft;
  out->table_end_reason = std::move(grid->table_end_reason);
  out->grid = std::move(grid->points);
  out->grid_states = std::move(grid->states);
  out->energy_grid = std::move(grid->report);
  out->solution = ToAnySolution(solution);
  out->arc_transitions = ConvertAll<Eigen::MatrixXd>(transitions);
  return absl::OkStatus();
}

// The result of a freshly solved nominal path of `System`.
template <class System>
absl::StatusOr<NominalResult> FromPath(const Aircraft& aircraft, const NominalPathT<System>& path,
                                       SolveStatistics statistics, const ProblemOptions& options,
                                       int threads) {
  using Traits = JobSystem<System>;
  NominalResult out;
  out.system = Traits::kKind;
  out.dash = path.dash;
  out.initial_weight_lbf = aircraft.weight_lbf();
  out.final_weight_lbf = Traits::kWeightIsState ? path.final_weight_lbf : aircraft.weight_lbf();
  out.liftoff_energy_ft = path.liftoff_energy_ft;
  out.final_time_s = path.final_time_s;
  out.final_load_factor = path.final_load_factor;
  out.hamiltonian_drift = path.report.hamiltonian_drift;
  out.statistics = std::move(statistics);
  if (absl::Status st = CompleteNominal(System(aircraft), path.solution, path.problem,
                                        Traits::Scale(path.dash, aircraft.weight_lbf()),
                                        path.liftoff_energy_ft, options, threads, {}, &out);
      !st.ok()) {
    return st;
  }
  return out;
}

void Append(const SolveStatistics& more, SolveStatistics* total) {
  total->solves += more.solves;
  total->newton_iterations.insert(total->newton_iterations.end(), more.newton_iterations.begin(),
                                  more.newton_iterations.end());
}

}  // namespace

absl::StatusOr<NominalResult> SolveNominal(const Aircraft& aircraft, const ProblemOptions& options,
                                           const ProgressFn& progress, int threads) {
  if (absl::Status st = ValidateOptionsFor(aircraft, options); !st.ok()) return st;
  threads = std::clamp(threads, 1, kMaxShootingThreads);
  const auto start = std::chrono::steady_clock::now();
  NominalOptions no;
  no.rtol = options.integration_rtol;
  no.fixed_final_time_s = options.final_time_s;
  no.threads = threads;
  auto path = ComputeNominalForAircraft(aircraft, no, progress);
  if (!path.ok()) return path.status();
  absl::StatusOr<NominalResult> out;
  if (SystemOf(options) == SystemKind::kVariableMass) {
    // Continued from the constant-weight path (mass_nominal.h).
    auto mass = ComputeVariableMassNominal(aircraft, *path, options.integration_rtol, threads);
    if (!mass.ok()) return mass.status();
    SolveStatistics statistics = path->statistics;
    Append(mass->statistics, &statistics);
    out = FromPath(aircraft, *mass, std::move(statistics), options, threads);
  } else {
    out = FromPath(aircraft, *path, path->statistics, options, threads);
  }
  if (!out.ok()) return out.status();
  out->statistics.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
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

// The stored nominal `earlier` of `System` checked (CheckStoredPath) and
// completed for this job's grid with its stored transition matrices, into `out`.
template <class System>
absl::Status ReuseStoredPath(const Aircraft& aircraft, const System& sys,
                             const NominalResult& earlier, const ProblemOptions& options,
                             int threads, NominalResult* out) {
  using Traits = JobSystem<System>;
  using Mat = typename ShootingSolverT<System>::Mat;
  if (Traits::kWeightIsState && earlier.initial_weight_lbf != aircraft.weight_lbf()) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "stored nominal: initial weight %.3f lbf, the aircraft's is %.3f lbf",
        earlier.initial_weight_lbf, aircraft.weight_lbf()));
  }
  ShootingProblemT<System::kStates> problem;
  problem.x0 = Traits::Initial(earlier.liftoff_energy_ft, aircraft.limits().terrain_altitude_ft,
                               aircraft.weight_lbf());
  problem.xf = Traits::Final(earlier.dash);
  const auto scale = Traits::Scale(earlier.dash, aircraft.weight_lbf());
  const ShootingSolutionT<System::kDim> stored = ToFixedSolution<System::kDim>(earlier.solution);
  if (absl::Status st = CheckStoredPath(sys, stored, problem, scale, options, threads); !st.ok()) {
    return st;
  }
  return CompleteNominal(sys, stored, problem, scale, problem.x0[0], options, threads,
                         ConvertAll<Mat>(earlier.arc_transitions), out);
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
  if (earlier.system != SystemOf(options)) {
    return absl::FailedPreconditionError(
        absl::StrFormat("stored nominal: of the %s system, this job is of the %s system",
                        SystemName(earlier.system), SystemName(SystemOf(options))));
  }
  NominalResult out;
  out.system = earlier.system;
  out.dash = earlier.dash;
  out.liftoff_energy_ft = earlier.liftoff_energy_ft;
  out.final_time_s = earlier.final_time_s;
  out.final_load_factor = earlier.final_load_factor;
  out.hamiltonian_drift = earlier.hamiltonian_drift;
  out.initial_weight_lbf = earlier.initial_weight_lbf;
  out.final_weight_lbf = earlier.final_weight_lbf;
  out.reused_from = reused_from;
  const absl::Status st = VisitSystem(earlier.system, aircraft, [&](const auto& sys) {
    return ReuseStoredPath(aircraft, sys, earlier, options, threads, &out);
  });
  if (!st.ok()) return st;
  out.statistics.solves = 0;
  out.statistics.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

#define GTGEN_INSTANTIATE_RANGE_ALONG(System)                                                \
  template absl::StatusOr<double> RangeAlong<System>(                                       \
      const System&, const ShootingSolutionT<System::kDim>&,                                 \
      const Eigen::Matrix<double, System::kStates, 1>&, double,                              \
      const Eigen::Matrix<double, System::kDim, 1>&);
GTGEN_INSTANTIATE_RANGE_ALONG(StateEulerSystem)
GTGEN_INSTANTIATE_RANGE_ALONG(VariableMassSystem)
#undef GTGEN_INSTANTIATE_RANGE_ALONG

}  // namespace gtgen::core
