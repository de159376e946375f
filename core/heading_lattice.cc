#include "core/heading_lattice.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>

#include "absl/strings/str_format.h"
#include "core/neighbor_ladder.h"
#include "core/nominal.h"
#include "core/shooting.h"

namespace gtgen::core {

namespace {

using TurningSolver = ShootingSolverT<TurningSystem>;
using TurningSolution = TurningSolver::Solution;

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// The nominal's tail from grid point k in 8-vectors (chi = lambda_chi = 0).
TurningSolution EmbeddedTail(const NominalResult& nominal, int k) {
  const ladder::Tail<StateEulerSystem::kDim> tail =
      ladder::NominalTail<StateEulerSystem::kDim>(nominal, k);
  TurningSolution out;
  out.node_times_s = tail.solution.node_times_s;
  for (const Vec6& y : tail.solution.nodes) out.nodes.push_back(TurningSystem::Embed(y));
  return out;
}

TurningSolver::Problem MemberProblem(const NominalResult& nominal, int k, double psi_rad) {
  const Vec6& y = nominal.grid_states[k];
  TurningSolver::Problem p;
  p.x0 = Eigen::Vector4d(y[kEnergy], y[kAltitude], y[kPathAngle], -psi_rad);
  p.xf = Eigen::Vector4d(nominal.dash.energy_ft, nominal.dash.altitude_ft, 0.0, 0.0);
  return p;
}

// Along a converged member: the largest fall of E below its running maximum
// while the energy-to-go is above the table's end (below it, near the dash
// point, the symmetric nominal itself overshoots E_d by about a foot and
// returns: no table point lies there), and the drift of H (every integration
// step of every arc).
absl::Status MemberChecks(TurningSolver& solver, const TurningSolver::Problem& problem,
                          TurningSolution solution, double table_end_energy_ft,
                          HeadingMember* m) {
  solution.nodes[0].head<4>() = problem.x0;
  std::vector<std::pair<double, Vec8>> samples;
  if (absl::Status st = solver.Trajectory(solution, &samples); !st.ok()) return st;
  double peak = -std::numeric_limits<double>::infinity(), fall = 0.0;
  const double h0 = solver.system().Hamiltonian(samples.front().second);
  double drift = 0.0;
  for (const auto& [t, y] : samples) {
    peak = std::max(peak, y[kTurnEnergy]);
    if (y[kTurnEnergy] < table_end_energy_ft) fall = std::max(fall, peak - y[kTurnEnergy]);
    drift = std::max(drift, std::abs(solver.system().Hamiltonian(y) - h0));
  }
  m->max_energy_fall_ft = fall;
  m->hamiltonian_drift = drift / std::max(1.0, std::abs(h0));
  return absl::OkStatus();
}

// Lift and exact gains of a converged member.
absl::Status MemberGains(TurningSolver& solver, const TurningSolver::Problem& problem,
                         const TurningSolution& solution, HeadingMember* m) {
  if (absl::Status st = solver.ArcTransitions(problem, solution, &m->arc_transitions); !st.ok()) {
    return st;
  }
  auto dl = solver.CostateSensitivity(problem, solution, &m->arc_transitions);
  if (!dl.ok()) return dl.status();
  Vec8 y0 = solution.nodes[0];
  y0.head<4>() = problem.x0;
  const TurningSystem& sys = solver.system();
  const Eigen::Vector2d u = sys.Lift(y0);
  m->u_v = u[0];
  m->u_h = u[1];
  const Eigen::Matrix<double, 2, 8> du = sys.LiftJacobian(y0);
  // d u / d x0 = du/dx + du/dlambda . dlambda/dx0; psi = -chi.
  const Eigen::Matrix<double, 2, 4> dudx = du.leftCols<4>() + du.rightCols<4>() * (*dl);
  m->exact_lift_gains.col(0) = dudx.col(kTurnAltitude);
  m->exact_lift_gains.col(1) = dudx.col(kTurnPathAngle);
  m->exact_lift_gains.col(2) = -dudx.col(kTurnHeading);
  return absl::OkStatus();
}

// One continuation solve at heading psi from `start`; checks on success.
struct Step {
  SolveReport report;
  TurningSolution solution;
  HeadingMember checks;
  bool energy_rises = false;
  absl::Status status;  // of the checks' integration
};

Step SolveAt(TurningSolver& solver, const NominalResult& nominal, int k, double psi_deg,
             const TurningSolution& start) {
  Step s;
  s.solution = start;
  const TurningSolver::Problem problem = MemberProblem(nominal, k, psi_deg * kRadPerDeg);
  s.report = solver.Solve(problem, &s.solution);
  if (!s.report.converged()) return s;
  const double table_end_energy_ft =
      nominal.dash.energy_ft - nominal.grid.back().energy_to_go_ft;
  s.status = MemberChecks(solver, problem, s.solution, table_end_energy_ft, &s.checks);
  s.energy_rises = s.status.ok() && s.checks.max_energy_fall_ft <= kEnergyFallToleranceFt;
  return s;
}

}  // namespace

Vec8 LatticeScale(const DashPoint& dash) {
  const double v = dash.speed_ft_s;
  return TurningSystem::Scale(ShootingScale(dash), 1.0, v * v / kGravityFtPerS2);
}

bool IsLatticeJob(const ProblemOptions& options) {
  return !(options.heading_to_go_deg.size() == 1 && options.heading_to_go_deg[0] == 0.0);
}

std::vector<NeighborTask> PlanLatticeTasks(const NominalResult& nominal) {
  std::vector<NeighborTask> tasks = PlanNeighborTasks(nominal);
  for (const GridPoint& g : nominal.grid) {
    tasks.push_back({g.index, Perturbation::kHeadingChain, 0});
    tasks.push_back({g.index, Perturbation::kPlusPsi, 0});
    tasks.push_back({g.index, Perturbation::kMinusPsi, 0});
  }
  return tasks;
}

std::vector<NeighborTask> PlanMemberTasks(const HeadingChainResult& chain) {
  std::vector<NeighborTask> tasks;
  for (const HeadingMember& m : chain.members) {
    if (m.heading_index == 0 || !m.converged) continue;
    for (Perturbation p : {Perturbation::kPlusH, Perturbation::kMinusH, Perturbation::kPlusGamma,
                           Perturbation::kMinusGamma, Perturbation::kPlusPsi,
                           Perturbation::kMinusPsi}) {
      tasks.push_back({chain.grid_index, p, m.heading_index});
    }
  }
  return tasks;
}

absl::StatusOr<HeadingChainResult> SolveHeadingChain(const Aircraft& aircraft,
                                                     const ProblemOptions& options,
                                                     const NominalResult& nominal,
                                                     int grid_index) {
  const auto start_time = std::chrono::steady_clock::now();
  if (nominal.system != SystemKind::kConstantWeight) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "heading chain: the 3-D lattice is built on a constant-weight nominal, not %s",
        SystemName(nominal.system)));
  }
  if (grid_index < 0 || grid_index >= static_cast<int>(nominal.grid.size()) ||
      nominal.grid_states.size() != nominal.grid.size()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "heading chain: grid index %d outside the nominal's %d grid points", grid_index,
        nominal.grid.size()));
  }
  const TurningSystem sys(aircraft);
  TurningSolver::Options so;
  so.rtol = options.integration_rtol;
  so.scale = LatticeScale(nominal.dash);
  auto solver_or = TurningSolver::Create(sys, so);
  if (!solver_or.ok()) return solver_or.status();
  TurningSolver& solver = **solver_or;
  HeadingChainResult out;
  out.grid_index = grid_index;
  const std::vector<double>& headings = options.heading_to_go_deg;
  for (size_t j = 0; j < headings.size(); ++j) {
    HeadingMember m;
    m.heading_index = static_cast<int>(j);
    m.heading_to_go_deg = headings[j];
    out.members.push_back(m);
  }
  TurningSolution current = EmbeddedTail(nominal, grid_index);
  double psi = 0.0;             // heading of `current` [deg] (solved once j = 0 is)
  double step = kHeadingFirstStepDeg;
  size_t j = 0;
  auto clip_from = [&](size_t first, const std::string& why) {
    for (size_t i = first; i < out.members.size(); ++i) {
      out.members[i].clipped = true;
      out.members[i].note = why;
    }
    out.psi_max_reason = why;
  };
  bool started = false;
  for (; j < headings.size(); ++j) {
    HeadingMember& m = out.members[j];
    const double target = headings[j];
    bool reached = false;
    Step last;
    while (!reached) {
      const double trial_psi = started ? std::min(target, psi + step) : target;
      Step s = SolveAt(solver, nominal, grid_index, trial_psi, current);
      ++out.solves;
      if (!s.report.converged() || !s.status.ok()) {
        if (!started || step * 0.5 < kHeadingMinStepDeg) {
          last = std::move(s);
          break;
        }
        step *= 0.5;
        continue;
      }
      if (!s.energy_rises) {
        // psi_max lies in (psi, trial_psi]: bisect it.
        double lo = psi, hi = trial_psi;
        TurningSolution lo_solution = current;
        while (hi - lo > kPsiMaxResolutionDeg) {
          const double mid = 0.5 * (lo + hi);
          Step b = SolveAt(solver, nominal, grid_index, mid, lo_solution);
          ++out.solves;
          if (b.report.converged() && b.energy_rises) {
            lo = mid;
            lo_solution = std::move(b.solution);
          } else {
            hi = mid;
          }
        }
        out.psi_max_deg = lo;
        clip_from(j, absl::StrFormat(
                         "energy stops rising along the member above heading-to-go %.4g deg "
                         "(at %.4g deg it falls by %.4g ft below its running maximum; "
                         "tolerance %.3g ft)",
                         lo, trial_psi, s.checks.max_energy_fall_ft, kEnergyFallToleranceFt));
        out.wall_s = Seconds(start_time);
        return out;
      }
      started = true;
      if (s.report.iterations <= kHeadingEasyIterations) {
        step = std::min(kHeadingMaxStepDeg, step * kHeadingStepGrowth);
      }
      psi = trial_psi;
      current = std::move(s.solution);
      last = std::move(s);
      reached = psi >= target;
    }
    m.report = last.report;
    if (!reached) {
      m.note = absl::StrFormat(
          "continuation in heading-to-go from %.4g deg failed at %.4g deg (step below %.4g deg): "
          "%s",
          psi, std::min(target, psi + step), kHeadingMinStepDeg,
          last.status.ok() ? DescribeSolve(last.report) : std::string(last.status.message()));
      out.psi_max_deg = psi;
      clip_from(j + 1, absl::StrFormat("above heading-to-go %.4g deg, where the chain failed",
                                       headings[j]));
      out.wall_s = Seconds(start_time);
      return out;
    }
    m.solution = ToAnySolution(current);
    m.max_energy_fall_ft = last.checks.max_energy_fall_ft;
    m.hamiltonian_drift = last.checks.hamiltonian_drift;
    const TurningSolver::Problem problem =
        MemberProblem(nominal, grid_index, target * kRadPerDeg);
    if (absl::Status st = MemberGains(solver, problem, current, &m); !st.ok()) {
      m.note = absl::StrFormat("exact gains: %s", st.message());
      out.psi_max_deg = psi;
      clip_from(j + 1, absl::StrFormat("above heading-to-go %.4g deg, where the exact gains "
                                       "failed", headings[j]));
      out.wall_s = Seconds(start_time);
      return out;
    }
    m.converged = true;
    out.psi_max_deg = target;
  }
  out.wall_s = Seconds(start_time);
  return out;
}

NeighborResult SolveLatticeNeighbor(const Aircraft& aircraft, const ProblemOptions& options,
                                    const NominalResult& nominal, const HeadingMember* centre,
                                    const NeighborTask& task,
                                    const NeighborSolveOptions& solve_options) {
  const auto start_time = std::chrono::steady_clock::now();
  NeighborResult out;
  out.task = task;
  out.system = SystemKind::kTurning;
  auto fail = [&](std::string message) {
    out.report.termination = Termination::kIntegratorFailure;
    out.report.message = std::move(message);
    out.wall_s = Seconds(start_time);
    return out;
  };
  const int k = task.grid_index;
  if (k < 0 || k >= static_cast<int>(nominal.grid.size()) ||
      nominal.grid_states.size() != nominal.grid.size()) {
    return fail(absl::StrFormat("grid index %d outside the nominal's %d grid points", k,
                                nominal.grid.size()));
  }
  if (task.heading_index < 0 ||
      task.heading_index >= static_cast<int>(options.heading_to_go_deg.size())) {
    return fail(absl::StrFormat("heading index %d outside the %d lattice headings",
                                task.heading_index, options.heading_to_go_deg.size()));
  }
  const double psi_deg = options.heading_to_go_deg[task.heading_index];
  TurningSolution tail;
  std::vector<Mat8> tail_phis;
  if (task.heading_index == 0) {
    tail = EmbeddedTail(nominal, k);
  } else {
    if (centre == nullptr || !centre->converged || centre->heading_index != task.heading_index) {
      return fail(absl::StrFormat("lattice point (%d, %d): no converged member to start from", k,
                                  task.heading_index));
    }
    tail = ToFixedSolution<TurningSystem::kDim>(centre->solution);
    // The centre's own arcs: their matrices known, and converged but for the
    // first, which starts at the perturbed state (its matrix left unknown:
    // integrated, as for the symmetric tasks).
    tail_phis = centre->arc_transitions;
  }
  Eigen::Vector4d delta = Eigen::Vector4d::Zero();
  switch (task.perturbation) {
    case Perturbation::kPlusH: delta[kTurnAltitude] = options.delta_h_ft; break;
    case Perturbation::kMinusH: delta[kTurnAltitude] = -options.delta_h_ft; break;
    case Perturbation::kPlusGamma: delta[kTurnPathAngle] = options.delta_gamma_rad; break;
    case Perturbation::kMinusGamma: delta[kTurnPathAngle] = -options.delta_gamma_rad; break;
    // psi = -chi: +delta_psi lowers chi(0).
    case Perturbation::kPlusPsi: delta[kTurnHeading] = -options.delta_psi_rad; break;
    case Perturbation::kMinusPsi: delta[kTurnHeading] = options.delta_psi_rad; break;
    default:
      return fail(absl::StrFormat("perturbation %s is not a lattice neighbor task",
                                  PerturbationName(task.perturbation)));
  }
  const TurningSystem sys(aircraft);
  TurningSolver::Options so;
  so.rtol = options.integration_rtol;
  so.scale = LatticeScale(nominal.dash);
  if (solve_options.max_iterations > 0) so.max_iterations = solve_options.max_iterations;
  so.reuse_jacobian = solve_options.chord;
  auto solver_or = TurningSolver::Create(sys, so);
  if (!solver_or.ok()) return fail(std::string(solver_or.status().message()));
  const TurningSolver::Problem centre_problem = MemberProblem(nominal, k, psi_deg * kRadPerDeg);
  if (task.heading_index > 0 && static_cast<int>(tail_phis.size()) != tail.arcs()) {
    // A member from a document (its matrices are not written): integrated
    // here, the same matrices bit for bit as the chain's (the same nodes, a
    // deterministic integrator), so a worker's result equals `gtgen local`'s.
    if (absl::Status st = (*solver_or)->ArcTransitions(centre_problem, tail, &tail_phis);
        !st.ok()) {
      return fail(absl::StrFormat("the centre's arc transition matrices: %s", st.message()));
    }
  }
  // The first arc starts at the perturbed state: its matrix is left unknown
  // (integrated), the others are the converged centre's.
  if (!tail_phis.empty()) tail_phis[0].setZero();
  ladder::LadderOutcome<TurningSystem> run = ladder::RunNeighborLadder(
      sys, **solver_or, so, centre_problem, delta, tail, tail_phis, solve_options);
  run.result.task = task;
  run.result.system = SystemKind::kTurning;
  if (!run.failed_setup) {
    Vec8 y0 = run.guess.nodes[0];
    y0.head<4>() = centre_problem.x0 + delta;
    const Eigen::Vector2d u = sys.Lift(y0);
    run.result.u_v0 = u[0];
    run.result.u_h0 = u[1];
    run.result.cl0 = u.norm();
  }
  run.result.wall_s = Seconds(start_time);
  return std::move(run.result);
}

}  // namespace gtgen::core
