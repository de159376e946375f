#include "core/neighbor_solve.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include "absl/strings/str_format.h"
#include "core/neighbor_ladder.h"

namespace gtgen::core {

const char* PerturbationName(Perturbation p) {
  switch (p) {
    case Perturbation::kCenter: return "center";
    case Perturbation::kPlusH: return "plus_h";
    case Perturbation::kMinusH: return "minus_h";
    case Perturbation::kPlusGamma: return "plus_gamma";
    case Perturbation::kMinusGamma: return "minus_gamma";
    case Perturbation::kPlusPsi: return "plus_psi";
    case Perturbation::kMinusPsi: return "minus_psi";
    case Perturbation::kHeadingChain: return "heading_chain";
  }
  return "unknown";
}

std::optional<Perturbation> PerturbationFromName(std::string_view name) {
  for (int k = 0; k < kPerturbationCount; ++k) {
    const auto p = static_cast<Perturbation>(k);
    if (name == PerturbationName(p)) return p;
  }
  return std::nullopt;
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
  const Vec yk = grid_states[task.grid_index];
  // Warm start: the nominal's tail from t_k.
  ladder::Tail<System::kDim> start = ladder::NominalTail<System::kDim>(nominal, task.grid_index);
  const Solution& tail = start.solution;
  const std::vector<Mat>& tail_phis = start.phis;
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
    default:
      return fail(absl::StrFormat("perturbation %s is a 3-D lattice task (heading_lattice.h)",
                                  PerturbationName(task.perturbation)));
  }
  ladder::LadderOutcome<System> run =
      ladder::RunNeighborLadder(sys, solver, so, centre, delta, tail, tail_phis, solve_options);
  run.result.task = task;
  run.result.system = Traits::kKind;
  if (run.failed_setup) return std::move(run.result);
  out = std::move(run.result);
  const Solution& guess = run.guess;
  Solver* final_solver = run.final_solver;
  Problem problem = centre;
  problem.x0 += delta;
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
