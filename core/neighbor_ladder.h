// The retry ladder of the neighbor solves (neighbor_solve.h), written once
// for every system and every kind of tail: the symmetric tasks start from the
// nominal's tail (neighbor_solve.cc), the 3-D lattice's from their centre
// member of the family of reference paths (heading_lattice.cc).
// Internal to the core: included by those two files only.
// Thread-safe: reentrant; each call uses the solver it is given.
#ifndef GTGEN_CORE_NEIGHBOR_LADDER_H_
#define GTGEN_CORE_NEIGHBOR_LADDER_H_

#include <algorithm>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/neighbor_solve.h"
#include "core/shooting.h"
#include "core/task_results.h"

namespace gtgen::core::ladder {

inline constexpr char kStrategyChord[] = "chord";
inline constexpr char kStrategyContinuation[] = "perturbation_continuation";
inline constexpr char kStrategyDenseMesh[] = "dense_mesh_continuation";
inline constexpr double kFirstContinuationStep = 0.25;   // attempt 2, of the perturbation
inline constexpr double kDenseMeshFirstStep = 0.125;     // attempt 3
inline constexpr int kDenseMeshIterationFactor = 2;      // attempt 3: iterations per solve
inline constexpr int kFastSolveIterations = 4;           // a step solved this fast grows
inline constexpr double kStepGrowth = 1.5;

// Adds the cost of `r` (iterations, wall time, evaluations) to `total` and
// takes its outcome (termination, message, residuals, worst node, drift).
inline void Accumulate(const SolveReport& r, SolveReport* total) {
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
inline std::vector<double> HalvedArcs(const std::vector<double>& times) {
  std::vector<double> out;
  for (size_t j = 0; j + 1 < times.size(); ++j) {
    out.push_back(times[j]);
    out.push_back(0.5 * (times[j] + times[j + 1]));
  }
  out.push_back(times.back());
  return out;
}


// A warm start for a tail problem: the solution and the transition matrices
// of its arcs (zero: unknown; empty: none known).
template <int N>
struct Tail {
  using Mat = Eigen::Matrix<double, N, N>;
  ShootingSolutionT<N> solution;
  std::vector<Mat> phis;
};

// The nominal's tail from grid point k, with t = 0 at the grid point: node 0
// the nominal's state there, then the nominal's nodes at least kMinTailArc_s
// from both ends. Its arcs after the first are unions of the nominal's arcs,
// and the system is autonomous: their transition matrices are products of the
// nominal's (the first arc starts off the nominal's nodes and is integrated;
// its matrix is left zero). `phis` is empty for a nominal without its arcs'
// matrices.
inline constexpr double kMinTailArc_s = 0.25;
template <int N>
Tail<N> NominalTail(const NominalResult& nominal, int k) {
  using Mat = Eigen::Matrix<double, N, N>;
  const ShootingSolutionT<N> nominal_solution = ToFixedSolution<N>(nominal.solution);
  const std::vector<Mat> transitions = ConvertAll<Mat>(nominal.arc_transitions);
  const GridPoint& g = nominal.grid[k];
  Tail<N> out;
  ShootingSolutionT<N>& tail = out.solution;
  tail.node_times_s.push_back(0.0);
  tail.nodes.push_back(nominal.grid_states[k]);
  const auto& nt = nominal_solution.node_times_s;
  std::vector<int> nominal_node;  // nominal node index of tail nodes 1..N
  for (size_t j = 1; j + 1 < nt.size(); ++j) {
    if (nt[j] - g.time_s < kMinTailArc_s || nominal.final_time_s - nt[j] < kMinTailArc_s) continue;
    tail.node_times_s.push_back(nt[j] - g.time_s);
    tail.nodes.push_back(nominal_solution.nodes[j]);
    nominal_node.push_back(static_cast<int>(j));
  }
  tail.node_times_s.push_back(nominal.final_time_s - g.time_s);
  nominal_node.push_back(static_cast<int>(nt.size()) - 1);
  if (transitions.size() + 1 == nt.size()) {
    out.phis.assign(tail.arcs(), Mat::Zero());
    for (int i = 1; i < tail.arcs(); ++i) {
      Mat phi = Mat::Identity();
      for (int j = nominal_node[i - 1]; j < nominal_node[i]; ++j) {
        phi = transitions[j] * phi;
      }
      out.phis[i] = phi;
    }
  }
  return out;
}

// What the ladder leaves for its caller: the attempts and the final iterate
// (in `result`: attempts, report, solution), and the solver that produced
// that iterate (the tail's own, or the denser mesh's) for the exact gains.
template <class System>
struct LadderOutcome {
  using Solver = ShootingSolverT<System>;
  NeighborResult result;
  typename Solver::Solution guess;
  Solver* final_solver = nullptr;
  std::unique_ptr<Solver> dense_solver;
  bool failed_setup = false;  // a solver could not be created (result.report says why)
};

// Runs the retry ladder of neighbor_solve.h on the problem `centre.x0 +
// delta` from `tail` (which solves `centre`), whose arcs after the first have
// the transition matrices `tail_phis` (empty: unknown). `solver` was created
// with `so`.
template <class System>
LadderOutcome<System> RunNeighborLadder(const System& sys, ShootingSolverT<System>& solver,
                                        const typename ShootingSolverT<System>::Options& so,
                                        const typename ShootingSolverT<System>::Problem& centre,
                                        const Eigen::Matrix<double, System::kStates, 1>& delta,
                                        const typename ShootingSolverT<System>::Solution& tail,
                                        const std::vector<typename ShootingSolverT<System>::Mat>&
                                            tail_phis,
                                        const NeighborSolveOptions& solve_options) {
  using Solver = ShootingSolverT<System>;
  using Solution = typename Solver::Solution;
  using Problem = typename Solver::Problem;
  constexpr int n = System::kStates;
  LadderOutcome<System> out;
  Problem problem = centre;
  problem.x0 += delta;
  const int max_attempts = std::clamp(solve_options.max_attempts, 1, kMaxNeighborAttempts);

  // Attempt 1: chord steps (or Newton) from the tail.
  Solution guess = tail;
  NeighborAttempt first;
  first.strategy = solve_options.chord ? kStrategyChord : kStrategyNewton;
  // The tail's arcs after the first are converged: chord steps take their
  // first residual from the first, perturbed arc alone (Newton integrates
  // them all, as it always did).
  first.report = solver.Solve(problem, &guess, tail_phis.empty() ? nullptr : &tail_phis,
                              /*known_arcs_converged=*/solve_options.chord);
  first.solves = 1;
  first.fraction_reached = first.report.converged() ? 1.0 : 0.0;
  out.result.attempts.push_back(first);
  out.final_solver = &solver;
  // Attempts 2 and 3: continuation in the perturbation, then on a denser mesh.
  Solution reached = tail;
  double fraction = 0.0;
  // A kCenter task has no perturbation to continue in: every fraction is the
  // problem of attempt 1, so it goes straight to the denser mesh (one step).
  const bool unperturbed = delta.isZero();
  std::vector<const char*> retries = {kStrategyContinuation, kStrategyDenseMesh};
  if (unperturbed) retries.erase(retries.begin());
  if (static_cast<int>(retries.size()) > max_attempts - 1) retries.resize(max_attempts - 1);
  std::vector<NeighborAttempt>& attempts = out.result.attempts;
  for (const char* strategy : retries) {
    if (attempts.back().report.converged()) break;
    ContinuationResult<System::kDim> c;
    if (std::string(strategy) == kStrategyContinuation) {
      c = ContinuePerturbation(solver, centre, delta, reached, fraction, kFirstContinuationStep,
                               kStrategyContinuation);
    } else {
      typename Solver::Options dense_options = so;
      dense_options.max_iterations = kDenseMeshIterationFactor * so.max_iterations;
      auto dense_or = Solver::Create(sys, dense_options);
      if (!dense_or.ok()) {
        out.failed_setup = true;
        out.result.report.termination = Termination::kIntegratorFailure;
        out.result.report.message = std::string(dense_or.status().message());
        return out;
      }
      out.dense_solver = std::move(*dense_or);
      Solution start = reached;
      Problem at = centre;
      at.x0 = centre.x0 + fraction * delta;
      start.nodes[0].template head<n>() = at.x0;
      if (absl::Status st = Remesh(*out.dense_solver, HalvedArcs(start.node_times_s), &start);
          !st.ok()) {
        NeighborAttempt failed;
        failed.strategy = kStrategyDenseMesh;
        failed.report.termination = Termination::kIntegratorFailure;
        failed.report.residual_norm = std::numeric_limits<double>::infinity();
        failed.report.message = absl::StrFormat("remeshing the iterate at fraction %.4g: %s",
                                                fraction, st.message());
        failed.fraction_reached = fraction;
        attempts.push_back(std::move(failed));
        break;
      }
      c = ContinuePerturbation(*out.dense_solver, centre, delta, start, fraction,
                               unperturbed ? 1.0 : kDenseMeshFirstStep, kStrategyDenseMesh);
      out.final_solver = out.dense_solver.get();
      c.attempt.report.message =
          absl::StrFormat("%d arcs (each of the %d halved), at most %d iterations per "
                          "solve; %s",
                          start.arcs(), reached.arcs(), dense_options.max_iterations,
                          c.attempt.report.message);
    }
    fraction = c.attempt.fraction_reached;
    reached = c.reached;
    guess = c.attempt.report.converged() ? c.reached : c.last;
    attempts.push_back(std::move(c.attempt));
  }
  out.result.report = attempts.back().report;
  out.result.solution = ToAnySolution(guess);
  out.guess = std::move(guess);
  return out;
}

}  // namespace gtgen::core::ladder

#endif  // GTGEN_CORE_NEIGHBOR_LADDER_H_
