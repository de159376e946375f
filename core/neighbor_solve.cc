#include "core/neighbor_solve.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include "absl/strings/str_format.h"

namespace gtgen::core {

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

template <class System>
NeighborResult SolveNeighborT(const System& sys, const ProblemOptions& options,
                              const NominalResult& nominal, const NeighborTask& task,
                              const NeighborSolveOptions& solve_options) {
  using Solver = ShootingSolverT<System>;
  using Solution = typename Solver::Solution;
  using Problem = typename Solver::Problem;
  using Vec = typename Solver::Vec;
  using Mat = typename Solver::Mat;
  using Traits = JobSystem<System>;
  constexpr int n = System::kStates;
  const Solution nominal_solution = ToFixedSolution<System::kDim>(nominal.solution);
  const std::vector<Mat> transitions = ConvertAll<Mat>(nominal.arc_transitions);
  const auto& grid_states = nominal.grid_states;
  NeighborResult out;
  out.task = task;
  out.system = Traits::kKind;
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
  so.scale = Traits::Scale(nominal.dash, nominal.initial_weight_lbf);
  if (solve_options.max_iterations > 0) so.max_iterations = solve_options.max_iterations;
  so.reuse_jacobian = solve_options.chord;
  auto solver_or = Solver::Create(sys, so);
  if (!solver_or.ok()) return fail(std::string(solver_or.status().message()));
  Solver& solver = **solver_or;
  const GridPoint& g = nominal.grid[task.grid_index];
  const Vec yk = grid_states[task.grid_index];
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
  centre.xf = Traits::Final(nominal.dash);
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
  out.solution = ToAnySolution(guess);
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
  if (SystemOf(options) != nominal.system) {
    NeighborResult out;
    out.task = task;
    out.system = nominal.system;
    out.report.termination = Termination::kIntegratorFailure;
    out.report.message = absl::StrFormat(
        "options.variable_mass = %s (the %s system) but the nominal was solved in the %s system",
        options.variable_mass ? "true" : "false", SystemName(SystemOf(options)),
        SystemName(nominal.system));
    return out;
  }
  return timed(VisitSystem(nominal.system, aircraft, [&](const auto& sys) {
    return SolveNeighborT(sys, options, nominal, task, solve_options);
  }));
}

}  // namespace gtgen::core
