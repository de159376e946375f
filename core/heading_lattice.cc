#include "core/heading_lattice.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <utility>

#include "absl/strings/str_format.h"
#include "core/energy_turn.h"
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

// The member of grid point k at heading-to-go psi starting at `altitude_ft`
// (the start rule's), with the nominal's energy and path angle there.
TurningSolver::Problem MemberProblem(const NominalResult& nominal, int k, double psi_rad,
                                     double altitude_ft) {
  const Vec6& y = nominal.grid_states[k];
  TurningSolver::Problem p;
  p.x0 = Eigen::Vector4d(y[kEnergy], altitude_ft, y[kPathAngle], -psi_rad);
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
  const TurningSystem& sys = solver.system();
  double peak = -std::numeric_limits<double>::infinity(), fall = 0.0;
  const double h0 = sys.Hamiltonian(samples.front().second);
  double drift = 0.0;
  for (const auto& [t, y] : samples) {
    peak = std::max(peak, y[kTurnEnergy]);
    if (y[kTurnEnergy] < table_end_energy_ft) fall = std::max(fall, peak - y[kTurnEnergy]);
    drift = std::max(drift, std::abs(sys.Hamiltonian(y) - h0));
  }
  m->max_energy_fall_ft = fall;
  m->hamiltonian_drift = drift / std::max(1.0, std::abs(h0));
  return absl::OkStatus();
}

// Lift and exact gains of a converged member; `dz` its UnknownsSensitivity
// (by `solver`, from its arc matrices) when known, else null.
absl::Status MemberGains(TurningSolver& solver, const TurningSolver::Problem& problem,
                         const TurningSolution& solution, const Eigen::MatrixXd* dz,
                         HeadingMember* m) {
  if (static_cast<int>(m->arc_transitions.size()) != solution.arcs()) {
    if (absl::Status st = solver.ArcTransitions(problem, solution, &m->arc_transitions);
        !st.ok()) {
      return st;
    }
  }
  absl::StatusOr<Eigen::Matrix4d> dl = dz != nullptr
                                           ? solver.CostateSensitivityOf(*dz)
                                           : solver.CostateSensitivity(problem, solution,
                                                                       &m->arc_transitions);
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
  std::vector<Mat8> phis;  // the solution's arc matrices (when energy rises and asked for)
  int solves = 0;
  bool by_chord = false;  // converged by chord steps (an easy step)
};

// What every solve of one chain shares: its two solvers (chord steps from
// the last member's arc matrices, the neighbor tasks' way, first; damped
// Newton when they fail), the nominal and grid point, and the start rule's
// state.
struct Chain {
  TurningSolver& newton;
  TurningSolver& chord;
  const NominalResult& nominal;
  int k = 0;
  StartRule rule = StartRule::kSymmetricNominal;
  // kEnergyTurn: the energy-turn altitude at heading 0 (with the psi = 0
  // member's lambda_E) and the last one found along the chain (the local
  // minimum followed), [ft].
  double energy_turn_altitude0_ft = 0.0;
  double last_energy_turn_altitude_ft = 0.0;
  // Chord steps of the symmetric system for the heading-0 member
  // (SolveHeadingZero); null: damped Newton in 3-D.
  ShootingSolver* symmetric = nullptr;
  double h_star_ft() const { return nominal.grid_states[k][kAltitude]; }
};

// The heading-0 member as the symmetric problem's: on the invariant
// subspace chi = lambda_chi = 0 the 3-D system's first six components follow
// the symmetric system exactly where the load limit does not bind
// (turning_dynamics.h), so the 3-D member at psi = 0 is the symmetric tail
// from grid point k embedded. Solved by chord steps from the nominal's tail
// with the nominal's own arc matrices (ladder::NominalTail; only the first
// arc's is integrated) at the chord rtol, embedded, and accepted when its
// 8-D residual, integrated as a chord trial is, meets the 3-D tolerance
// (not where the load limit binds along it). This replaces damped Newton in
// 3-D from the embedded tail: two to four sensitivity integrations of the
// 8-D system, at rtol 1e-11, whose residual noise (up to 2e-9 on the default
// F-4 grid) is above the tolerance. False, `s` untouched, when the symmetric
// chord steps fail or the residual does not meet it: Newton then.
bool SolveHeadingZero(Chain& c, const TurningSolver::Problem& problem, Step* s) {
  if (c.symmetric == nullptr) return false;
  ladder::Tail<StateEulerSystem::kDim> tail =
      ladder::NominalTail<StateEulerSystem::kDim>(c.nominal, c.k);
  if (static_cast<int>(tail.phis.size()) != tail.solution.arcs()) return false;
  ShootingProblem symmetric;
  symmetric.x0 = problem.x0.head<3>();
  symmetric.xf = problem.xf.head<3>();
  SolveReport report = c.symmetric->Solve(symmetric, &tail.solution, &tail.phis,
                                          /*known_arcs_converged=*/false);
  if (!report.converged()) return false;
  TurningSolution solution;
  solution.node_times_s = tail.solution.node_times_s;
  for (const Vec6& y : tail.solution.nodes) solution.nodes.push_back(TurningSystem::Embed(y));
  const absl::StatusOr<double> norm = c.chord.ResidualNorm(problem, solution);
  if (!norm.ok() || !(*norm <= c.chord.options().tolerance)) return false;
  report.residual_norm = *norm;
  report.message = absl::StrFormat(
      "the symmetric tail solved by chord steps (%s) and embedded: 3-D residual %.3e",
      report.message, *norm);
  s->report = std::move(report);
  s->solution = std::move(solution);
  s->solves = 1;
  s->by_chord = true;
  return true;
}

// Solves the member at psi_deg starting at altitude_ft. With `start_phis`
// (the arc matrices of `start`): chord steps first (Broyden-updated, from
// c.chord), from `guess` when given (a predicted iterate, not converged: every
// arc is integrated) or else from `start` (its first arc's matrix integrated
// at the new start); damped Newton from `start` when they fail. `want_phis`:
// integrate the converged solution's arc matrices (a member of the lattice or
// the next continuation step's start; not for the root finder of psi_max).
Step SolveAt(Chain& c, double psi_deg, double altitude_ft, const TurningSolution& start,
             const std::vector<Mat8>& start_phis, bool want_phis,
             const TurningSolution* guess = nullptr) {
  Step s;
  const TurningSolver::Problem problem =
      MemberProblem(c.nominal, c.k, psi_deg * kRadPerDeg, altitude_ft);
  TurningSolver* used = &c.newton;
  if (start_phis.empty() && psi_deg == 0.0) {
    if (SolveHeadingZero(c, problem, &s)) used = &c.chord;
  } else if (static_cast<int>(start_phis.size()) == start.arcs()) {
    // Every arc of `start` converged with known matrices but the first,
    // which starts at the new heading (or altitude).
    std::vector<Mat8> phis = start_phis;
    phis[0].setZero();
    s.solution = guess != nullptr ? *guess : start;
    s.report = c.chord.Solve(problem, &s.solution, &phis,
                             /*known_arcs_converged=*/guess == nullptr);
    s.solves = 1;
    used = &c.chord;
    s.by_chord = s.report.converged();
  }
  if (!s.report.converged()) {
    s.solution = start;
    s.report = c.newton.Solve(problem, &s.solution);
    ++s.solves;
    used = &c.newton;
  }
  if (!s.report.converged()) return s;
  const double table_end_energy_ft =
      c.nominal.dash.energy_ft - c.nominal.grid.back().energy_to_go_ft;
  s.status = MemberChecks(*used, problem, s.solution, table_end_energy_ft, &s.checks);
  s.energy_rises = s.status.ok() && s.checks.max_energy_fall_ft <= kEnergyFallToleranceFt;
  if (s.energy_rises && want_phis) {
    // The next step's chord Jacobian, the member's exact gains.
    s.status = c.newton.ArcTransitions(problem, s.solution, &s.phis);
    if (!s.status.ok()) s.energy_rises = false;
  }
  return s;
}

// A converged member on the continuation path: its heading, the solver's
// scaled unknowns (Unknowns) and their tangent d z / d psi per degree along
// the path (empty when unknown).
struct PathPoint {
  double psi_deg = 0.0;
  Eigen::VectorXd z;
  Eigen::VectorXd tangent;
};

// The path tangent from a member's UnknownsSensitivity `dz`: chi(0) = -psi,
// and the start altitude moving by `altitude_slope_ft_per_deg` (0 under the
// symmetric-nominal rule).
Eigen::VectorXd PathTangent(const Eigen::MatrixXd& dz, const Vec8& scale,
                            double altitude_slope_ft_per_deg) {
  return dz.col(kTurnHeading) * (-kRadPerDeg / scale[kTurnHeading]) +
         dz.col(kTurnAltitude) * (altitude_slope_ft_per_deg / scale[kTurnAltitude]);
}

// The unknowns predicted at psi_deg: the cubic Hermite polynomial through
// `last` and `before` (values and tangents; error fourth order in the step)
// when both have tangents of the same size, else `last` moved along its
// tangent (second order).
Eigen::VectorXd PredictUnknowns(const PathPoint& last, const PathPoint* before, double psi_deg) {
  const double s = psi_deg - last.psi_deg;
  if (before == nullptr || before->tangent.size() != last.tangent.size() ||
      before->psi_deg == last.psi_deg) {
    return last.z + s * last.tangent;
  }
  const double d = last.psi_deg - before->psi_deg;
  const double u = (psi_deg - before->psi_deg) / d;  // > 1: extrapolated
  const double u2 = u * u, u3 = u2 * u;
  return (2 * u3 - 3 * u2 + 1) * before->z + (u3 - 2 * u2 + u) * d * before->tangent +
         (-2 * u3 + 3 * u2) * last.z + (u3 - u2) * d * last.tangent;
}

// The start altitude the energy-turn rule gives a converged member at psi:
// h*(e) + h_ET(lambda_E(0), lambda_chi(0), psi) - h_ET(e, 0) (ProblemOptions
// StartRule), following the local minimum of the last one.
absl::StatusOr<double> EnergyTurnStart(const Chain& c, const TurningSystem& system,
                                       const TurningSolution& solution, double psi_deg) {
  const Vec8& y0 = solution.nodes[0];
  auto et = EnergyTurnAltitude(system, c.nominal.grid_states[c.k][kEnergy], -psi_deg * kRadPerDeg,
                               y0[kTurnLambdaE], y0[kTurnLambdaChi],
                               c.last_energy_turn_altitude_ft);
  if (!et.ok()) return et.status();
  return c.h_star_ft() + (et->altitude_ft - c.energy_turn_altitude0_ft);
}

// SolveAt under the start rule: for kEnergyTurn, the fixed point
// h(0) = EnergyTurnStart(member(h(0))) by re-solves (each from the last, only
// its first arc's start moved) from `altitude_guess_ft`: one substitution
// step, then secant steps on the residual EnergyTurnStart(h) - h (plain
// substitution took 4x the solves of the symmetric rule on the F-4), until
// the residual is below kStartRuleToleranceFt, in at most
// kStartRuleIterations solves.
Step SolveMember(Chain& c, const TurningSystem& system, double psi_deg,
                 double altitude_guess_ft, const TurningSolution& start,
                 const std::vector<Mat8>& start_phis, bool want_phis, double* altitude_ft,
                 const TurningSolution* guess = nullptr) {
  *altitude_ft = c.rule == StartRule::kEnergyTurn && psi_deg > 0.0 ? altitude_guess_ft
                                                                   : c.h_star_ft();
  if (c.rule != StartRule::kEnergyTurn || psi_deg == 0.0) {
    return SolveAt(c, psi_deg, *altitude_ft, start, start_phis, want_phis, guess);
  }
  Step s = SolveAt(c, psi_deg, *altitude_ft, start, start_phis, false, guess);
  int solves = s.solves;
  double previous_altitude = 0.0, previous_residual = 0.0;
  for (int it = 1;; ++it) {
    if (!s.report.converged() || !s.status.ok()) break;
    auto next = EnergyTurnStart(c, system, s.solution, psi_deg);
    if (!next.ok()) {
      s.status = next.status();
      break;
    }
    const double change = *next - *altitude_ft;
    if (std::abs(change) <= kStartRuleToleranceFt) {
      c.last_energy_turn_altitude_ft = c.energy_turn_altitude0_ft + (*altitude_ft - c.h_star_ft());
      if (want_phis && s.energy_rises) {
        const TurningSolver::Problem problem =
            MemberProblem(c.nominal, c.k, psi_deg * kRadPerDeg, *altitude_ft);
        s.status = c.newton.ArcTransitions(problem, s.solution, &s.phis);
        if (!s.status.ok()) s.energy_rises = false;
      }
      break;
    }
    if (it == kStartRuleIterations) {
      s.status = absl::InternalError(absl::StrFormat(
          "energy-turn start rule at heading-to-go %.4g deg: the start altitude still moved "
          "by %.3g ft after %d solves (tolerance %.3g ft; last %.6g ft)",
          psi_deg, change, it, kStartRuleToleranceFt, *next));
      break;
    }
    double step = change;  // substitution
    if (it > 1 && change != previous_residual) {
      step = -change * (*altitude_ft - previous_altitude) / (change - previous_residual);
    }
    previous_altitude = *altitude_ft;
    previous_residual = change;
    *altitude_ft += step;
    const TurningSolution from = s.solution;
    s = SolveAt(c, psi_deg, *altitude_ft, from, start_phis, false);
    solves += s.solves;
  }
  s.solves = solves;
  return s;
}

// The search for psi_max follows G(psi) = fall^(2/3) - tol^(2/3) (fall the
// member's largest energy fall [ft], tol kEnergyFallToleranceFt): past the
// heading psi_0 where a local minimum of E(t) first appears, the fall grows as
// (psi - psi_0)^(3/2) (fitted exponents 1.5 near psi_0 to 1.9 ten degrees
// past it: 0.0195 ft 0.09 deg past, 0.97 ft at 1.2 deg, 60 ft at 10.6 deg on
// the default F-4 grid's index 20), so G is nearly linear above psi_0. Below
// psi_0 the fall is 0 and G says nothing (a hinge): a member there gives no
// slope. (The smallest dE/dt, tried before, is no guide at all: it stays
// near its psi = 0 value and drops abruptly as psi crosses psi_max.)
double FallIndicator(double fall_ft) {
  return std::cbrt(fall_ft * fall_ft) -
         std::cbrt(kEnergyFallToleranceFt * kEnergyFallToleranceFt);
}

// An interpolated trial is moved by this fraction of kPsiMaxResolutionDeg past
// its estimate, away from the bracket end the last trial moved: when the
// estimate is good, the trial lands on the other side of psi_max and the
// bracket closes to under the resolution.
constexpr double kPsiMaxNudge = 0.4;
// An interpolated trial is kept this far inside the bracket: a twentieth of
// it, but at most a fifth of the resolution (a secant estimate from above in
// a wide bracket is good to a few hundredths of a degree; a wider margin
// would throw it away).
constexpr double kPsiMaxInterior = 0.05;
constexpr double kPsiMaxInteriorMaxDeg = 0.2 * kPsiMaxResolutionDeg;
// Trials by interpolation before the search falls back to bisection alone
// (bisection of a 15 deg bracket to 0.1 deg takes 8).
constexpr int kPsiMaxInterpolatedTrials = 6;

// A heading of the search and its indicator (NaN: no fall known).
struct PsiSample {
  double psi_deg = 0.0;
  double g = std::numeric_limits<double>::quiet_NaN();
};

// The next trial of the search in (lo, hi): the zero of G by regula falsi
// when lo's member has a fall (G known there), else by the secant through
// the two nearest members above psi_max (`hi`, `above`); NaN when neither is
// known (bisect).
double InterpolatedTrial(const PsiSample& lo, const PsiSample& hi, const PsiSample& above,
                         bool lo_moved_last) {
  double estimate = std::numeric_limits<double>::quiet_NaN();
  if (std::isfinite(lo.g) && lo.g > FallIndicator(0.0) && hi.g > lo.g) {
    estimate = hi.psi_deg - hi.g * (hi.psi_deg - lo.psi_deg) / (hi.g - lo.g);
  } else if (std::isfinite(hi.g) && std::isfinite(above.g) && above.g > hi.g) {
    estimate = hi.psi_deg - hi.g * (above.psi_deg - hi.psi_deg) / (above.g - hi.g);
  }
  if (!std::isfinite(estimate)) return estimate;
  const double width = hi.psi_deg - lo.psi_deg;
  const double nudged =
      estimate + (lo_moved_last ? 1.0 : -1.0) * kPsiMaxNudge * kPsiMaxResolutionDeg;
  const double margin = std::min(kPsiMaxInterior * width, kPsiMaxInteriorMaxDeg);
  return std::clamp(nudged, lo.psi_deg + margin, hi.psi_deg - margin);
}

// psi_max in the bracket (lo, hi] [deg]: energy rises along the member at
// lo (`lo_solution`, whose arc matrices are `lo_phis`; its fall `lo_fall_ft`)
// and not at hi (its fall `hi_fall_ft`). Narrowed to kPsiMaxResolutionDeg by
// InterpolatedTrial, safeguarded by bisection; each trial solved by chord
// steps with the lower member's arc matrices (a stale Jacobian serves), from
// the linear interpolation between the bracket's two members (`hi_solution`,
// the member at hi when known: the bracket narrows, so its error falls as
// the width squared) or else from lo's member moved along `lo_tangent`
// (PathPoint; per degree). Returns the largest heading found at which energy
// rises.
double LocatePsiMax(Chain& c, const TurningSystem& system, double lo_deg, double hi_deg,
                    double lo_fall_ft, double hi_fall_ft, double lo_altitude_ft,
                    TurningSolution lo_solution, const std::vector<Mat8>& lo_phis,
                    const Eigen::VectorXd& lo_tangent, TurningSolution hi_solution,
                    int* solves) {
  PsiSample lo{lo_deg, FallIndicator(lo_fall_ft)}, hi{hi_deg, FallIndicator(hi_fall_ft)};
  const Eigen::VectorXd tangent = lo_tangent;
  PsiSample above;  // the member above psi_max next above hi
  bool lo_moved_last = false;
  for (int trials = 0; hi.psi_deg - lo.psi_deg > kPsiMaxResolutionDeg; ++trials) {
    double trial = trials < kPsiMaxInterpolatedTrials
                       ? InterpolatedTrial(lo, hi, above, lo_moved_last)
                       : std::numeric_limits<double>::quiet_NaN();
    if (!std::isfinite(trial)) trial = 0.5 * (lo.psi_deg + hi.psi_deg);
    double altitude_ft = lo_altitude_ft;
    std::unique_ptr<TurningSolution> predicted;
    const Eigen::VectorXd z_lo = c.newton.Unknowns(lo_solution);
    if (hi_solution.arcs() == lo_solution.arcs()) {
      predicted = std::make_unique<TurningSolution>(lo_solution);
      const double f = (trial - lo.psi_deg) / (hi.psi_deg - lo.psi_deg);
      c.newton.SetUnknowns(z_lo + f * (c.newton.Unknowns(hi_solution) - z_lo), predicted.get());
    } else if (tangent.size() == z_lo.size()) {
      predicted = std::make_unique<TurningSolution>(lo_solution);
      c.newton.SetUnknowns(z_lo + (trial - lo.psi_deg) * tangent, predicted.get());
    }
    Step b = SolveMember(c, system, trial, lo_altitude_ft, lo_solution, lo_phis,
                         /*want_phis=*/false, &altitude_ft, predicted.get());
    *solves += b.solves;
    const bool solved = b.report.converged() && b.status.ok();
    const double g = solved ? FallIndicator(b.checks.max_energy_fall_ft)
                            : std::numeric_limits<double>::quiet_NaN();
    if (solved && b.energy_rises) {
      lo = {trial, g};
      lo_solution = std::move(b.solution);
      lo_altitude_ft = altitude_ft;
      lo_moved_last = true;
    } else {
      above = hi;
      hi = {trial, g};
      hi_solution = solved ? std::move(b.solution) : TurningSolution();
      lo_moved_last = false;
    }
  }
  return lo.psi_deg;
}

// The psi_max search's trials only tell whether energy falls along a member
// by more than kEnergyFallToleranceFt (1e-2 ft); no table value comes from
// them. Their chord steps integrate at the sensitivity integrations' rtol
// (ProblemOptions::integration_rtol, 1e-11 by default) instead of kChordRtol,
// and stop at this scaled residual and estimated error: 1e-9 of E's scale
// (the dash energy, ~1e5 ft on the F-4) is ~1e-4 ft, a hundredth of the fall
// tolerance, and the fall grows by 2e-2 ft within 0.1 deg (kPsiMaxResolutionDeg)
// past its onset. Measured on every sixth chain of the default F-4 grid:
// psi_max moved by at most 1.6e-6 deg, every member and gain bit for bit the
// same (the search's trials are not lattice members); a trial costs about a
// quarter of a full-accuracy one (docs/benchmarks.md).
constexpr double kScreeningTolerance = 1e-9;

// lambda_chi's shooting scale as a fraction of V_d^2 / g (~1e5 ft/rad on the
// F-4): 0.1, a scaled tolerance of 1e-10 is 1e-6 ft/rad, 14x the integration
// error of lambda_chi (rtol 1e-11 times |lambda_chi| <= 7e3 ft/rad). At 1
// the tolerance (1e-5 ft/rad) left u_h ~4e-13 of noise, and the one-sided
// gamma quotients of the cross gain du_h/dgamma (~1e-2) agreed to < 4 digits
// at 8 % of a 16 x 4 lattice's points (0 % at 0.1; docs/numerical-results.md).
constexpr double kLambdaChiScaleFraction = 0.1;

}  // namespace

Vec8 LatticeScale(const DashPoint& dash) {
  const double v = dash.speed_ft_s;
  return TurningSystem::Scale(ShootingScale(dash), 1.0,
                              kLambdaChiScaleFraction * v * v / kGravityFtPerS2);
}


bool IsLatticeJob(const ProblemOptions& options) {
  return !(options.heading_to_go_deg.size() == 1 && options.heading_to_go_deg[0] == 0.0);
}

std::vector<NeighborTask> PlanLatticeTasks(const NominalResult& nominal) {
  std::vector<NeighborTask> tasks = PlanNeighborTasks(nominal);
  for (const GridPoint& g : nominal.grid) {
    tasks.push_back({g.index, Perturbation::kHeadingChain, 0});
  }
  return tasks;
}

std::vector<NeighborTask> PlanMemberTasks(const HeadingChainResult& chain,
                                          bool heading_zero_psi) {
  std::vector<NeighborTask> tasks;
  for (const HeadingMember& m : chain.members) {
    if (!m.converged) continue;
    if (m.heading_index == 0) {
      if (heading_zero_psi) {
        tasks.push_back({chain.grid_index, Perturbation::kPlusPsi, 0});
        tasks.push_back({chain.grid_index, Perturbation::kMinusPsi, 0});
      }
      continue;
    }
    for (Perturbation p : {Perturbation::kPlusH, Perturbation::kMinusH, Perturbation::kPlusGamma,
                           Perturbation::kMinusGamma, Perturbation::kPlusPsi,
                           Perturbation::kMinusPsi}) {
      tasks.push_back({chain.grid_index, p, m.heading_index});
    }
  }
  return tasks;
}

namespace {

// kEnergyTurn: the energy-turn altitude at heading 0 from the converged
// psi = 0 member (its lambda_E; lambda_chi = 0), the local minimum nearest
// h*(e).
absl::Status StartEnergyTurnRule(Chain& c, const TurningSystem& system,
                                 const TurningSolution& member0) {
  const Vec8& y0 = member0.nodes[0];
  auto et = EnergyTurnAltitude(system, c.nominal.grid_states[c.k][kEnergy], 0.0,
                               y0[kTurnLambdaE], 0.0, c.h_star_ft());
  if (!et.ok()) return et.status();
  c.energy_turn_altitude0_ft = et->altitude_ft;
  c.last_energy_turn_altitude_ft = et->altitude_ft;
  return absl::OkStatus();
}

// Members above heading index j cannot be solved (neither converged nor
// clipped: failed, with `why`).
void FailAbove(size_t j, const std::string& why, HeadingChainResult* out) {
  for (size_t i = j + 1; i < out->members.size(); ++i) out->members[i].note = why;
  out->psi_max_reason = why;
}

}  // namespace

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
  TurningSolver::Options chord_options = so;
  chord_options.reuse_jacobian = true;
  chord_options.broyden = true;
  chord_options.apply_last_correction = true;
  // Far from the root (a chain step starts 1e-5 to 3e-2 away in the scaled
  // residual) the trials need not be integrated at 1e-15.
  chord_options.coarse_rtol = options.integration_rtol;
  auto chord_or = TurningSolver::Create(sys, chord_options);
  if (!chord_or.ok()) return chord_or.status();
  TurningSolver::Options screen_options = chord_options;
  screen_options.chord_rtol = options.integration_rtol;
  screen_options.coarse_rtol = 0.0;  // its trials are at that rtol already
  screen_options.tolerance = kScreeningTolerance;
  screen_options.chord_error_tolerance = kScreeningTolerance;
  auto screen_or = TurningSolver::Create(sys, screen_options);
  if (!screen_or.ok()) return screen_or.status();
  // The heading-0 member's symmetric chord steps (SolveHeadingZero).
  const StateEulerSystem symmetric_system(aircraft);
  ShootingSolver::Options symmetric_options;
  symmetric_options.rtol = options.integration_rtol;
  symmetric_options.scale = ShootingScale(nominal.dash);
  symmetric_options.reuse_jacobian = true;
  symmetric_options.apply_last_correction = true;
  auto symmetric_or = ShootingSolver::Create(symmetric_system, symmetric_options);
  if (!symmetric_or.ok()) return symmetric_or.status();
  Chain c{**solver_or, **chord_or, nominal, grid_index, options.start_rule};
  c.symmetric = symmetric_or->get();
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
  std::vector<Mat8> current_phis;  // empty until the first member
  double psi = 0.0;             // heading of `current` [deg] (solved once j = 0 is)
  double altitude = c.h_star_ft();  // start altitude of `current` [ft]
  double current_fall_ft = 0.0;     // the largest energy fall along `current` [ft]
  // The heading and start altitude before `current` on the continuation
  // path, for the secant predictor of the start altitude (energy_turn).
  bool has_previous = false;
  double previous_psi = 0.0, previous_altitude = altitude;
  TurningSolution previous_member;  // the member at previous_psi
  // The path points of `current` and `previous_member` for the predictor,
  // and current's UnknownsSensitivity (empty: unknown).
  PathPoint current_point, previous_point;
  Eigen::MatrixXd current_dz;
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
  bool rule_failed = false;  // the energy-turn rule has no start at heading 0
  for (; j < headings.size(); ++j) {
    HeadingMember& m = out.members[j];
    const double target = headings[j];
    bool reached = false;
    Step last;
    while (!reached) {
      const double trial_psi = started ? std::min(target, psi + step) : target;
      double altitude_guess = altitude, trial_altitude = altitude;
      if (has_previous) {
        altitude_guess += (trial_psi - psi) / (psi - previous_psi) * (altitude - previous_altitude);
      }
      // The Hermite predictor through the last two members (PredictUnknowns),
      // else the secant through them (the same node times): its error is
      // second order in the step, the last member's first order.
      std::unique_ptr<TurningSolution> predicted;
      if (current_point.tangent.size() > 0) {
        predicted = std::make_unique<TurningSolution>(current);
        solver.SetUnknowns(
            PredictUnknowns(current_point, has_previous ? &previous_point : nullptr, trial_psi),
            predicted.get());
      } else if (has_previous && previous_member.arcs() == current.arcs()) {
        predicted = std::make_unique<TurningSolution>(current);
        const double ratio = (trial_psi - psi) / (psi - previous_psi);
        for (size_t i = 0; i < current.nodes.size(); ++i) {
          predicted->nodes[i] += ratio * (current.nodes[i] - previous_member.nodes[i]);
        }
      }
      Step s = SolveMember(c, sys, trial_psi, altitude_guess, current, current_phis,
                           /*want_phis=*/true, &trial_altitude, predicted.get());
      out.solves += s.solves;
      if (!s.report.converged() || !s.status.ok()) {
        if (!started || step * 0.5 < kHeadingMinStepDeg) {
          last = std::move(s);
          break;
        }
        step *= 0.5;
        continue;
      }
      if (!s.energy_rises) {
        Chain search{c.newton, **screen_or, nominal, grid_index, c.rule,
                     c.energy_turn_altitude0_ft, c.last_energy_turn_altitude_ft};
        out.psi_max_deg =
            LocatePsiMax(search, sys, psi, trial_psi, current_fall_ft, s.checks.max_energy_fall_ft,
                         altitude, current, current_phis, current_point.tangent,
                         s.status.ok() ? s.solution : TurningSolution(), &out.solves);
        clip_from(j, absl::StrFormat(
                         "energy stops rising along the member above heading-to-go %.4g deg "
                         "(at %.4g deg it falls by %.4g ft below its running maximum; "
                         "tolerance %.3g ft)",
                         out.psi_max_deg, trial_psi, s.checks.max_energy_fall_ft,
                         kEnergyFallToleranceFt));
        out.wall_s = Seconds(start_time);
        return out;
      }
      started = true;
      if (s.by_chord || s.report.iterations <= kHeadingEasyIterations) {
        step = std::min(kHeadingMaxStepDeg, step * kHeadingStepGrowth);
      }
      if (psi != trial_psi) {
        has_previous = true;
        previous_psi = psi;
        previous_altitude = altitude;
        previous_member = current;
        previous_point = std::move(current_point);
      }
      if (trial_psi == 0.0 && c.rule == StartRule::kEnergyTurn) {
        if (absl::Status st = StartEnergyTurnRule(c, sys, s.solution); !st.ok()) {
          FailAbove(0, absl::StrFormat("energy-turn start rule at heading-to-go 0: %s",
                                       st.message()), &out);
          rule_failed = true;
        }
      }
      // The member's tangent (for the next step's predictor and its exact
      // gains), from its arc matrices; left unknown if the theorem fails.
      const TurningSolver::Problem problem =
          MemberProblem(nominal, grid_index, trial_psi * kRadPerDeg, trial_altitude);
      auto dz = solver.UnknownsSensitivity(problem, s.solution, &s.phis);
      current_dz = dz.ok() ? std::move(*dz) : Eigen::MatrixXd();
      current_point = {trial_psi, solver.Unknowns(s.solution), Eigen::VectorXd()};
      if (current_dz.size() > 0) {
        const double slope = has_previous ? (trial_altitude - previous_altitude) /
                                                (trial_psi - previous_psi)
                                          : 0.0;
        current_point.tangent = PathTangent(current_dz, solver.options().scale, slope);
      }
      psi = trial_psi;
      altitude = trial_altitude;
      current = std::move(s.solution);
      current_phis = std::move(s.phis);
      current_fall_ft = s.checks.max_energy_fall_ft;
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
    m.start_altitude_ft = altitude;
    m.arc_transitions = current_phis;
    m.max_energy_fall_ft = last.checks.max_energy_fall_ft;
    m.hamiltonian_drift = last.checks.hamiltonian_drift;
    const TurningSolver::Problem problem =
        MemberProblem(nominal, grid_index, target * kRadPerDeg, altitude);
    if (absl::Status st = MemberGains(solver, problem, current,
                                      current_dz.size() > 0 ? &current_dz : nullptr, &m);
        !st.ok()) {
      m.note = absl::StrFormat("exact gains: %s", st.message());
      out.psi_max_deg = psi;
      clip_from(j + 1, absl::StrFormat("above heading-to-go %.4g deg, where the exact gains "
                                       "failed", headings[j]));
      out.wall_s = Seconds(start_time);
      return out;
    }
    m.converged = true;
    out.psi_max_deg = target;
    if (rule_failed) break;  // the members above failed (FailAbove)
  }
  out.wall_s = Seconds(start_time);
  return out;
}

bool MemberTransitionCache::Matches(const Entry& e, const HeadingMember& member,
                                    int grid_index) {
  // Exact comparisons: a hit must be the same member, bit for bit (NaN start
  // altitudes, of members read from old documents, compare by their bits).
  if (e.grid_index != grid_index || e.heading_index != member.heading_index ||
      std::memcmp(&e.start_altitude_ft, &member.start_altitude_ft, sizeof(double)) != 0 ||
      e.solution.node_times_s != member.solution.node_times_s ||
      e.solution.nodes.size() != member.solution.nodes.size()) {
    return false;
  }
  for (size_t i = 0; i < e.solution.nodes.size(); ++i) {
    const Eigen::VectorXd& a = e.solution.nodes[i];
    const Eigen::VectorXd& b = member.solution.nodes[i];
    if (a.size() != b.size() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) != 0) {
      return false;
    }
  }
  return true;
}

bool MemberTransitionCache::Find(const HeadingMember& member, int grid_index,
                                 std::vector<Mat8>* phis) {
  std::lock_guard<std::mutex> lock(mu_);
  ++clock_;
  for (Entry& e : entries_) {
    if (Matches(e, member, grid_index)) {
      e.last_used = clock_;
      *phis = e.phis;
      ++hits_;
      return true;
    }
  }
  ++misses_;
  return false;
}

void MemberTransitionCache::Insert(const HeadingMember& member, int grid_index,
                                   const std::vector<Mat8>& phis) {
  std::lock_guard<std::mutex> lock(mu_);
  for (const Entry& e : entries_) {
    if (Matches(e, member, grid_index)) return;  // another thread was first
  }
  if (capacity_ == 0) return;
  Entry entry{grid_index, member.heading_index, member.start_altitude_ft, member.solution, phis,
              clock_};
  if (entries_.size() < capacity_) {
    entries_.push_back(std::move(entry));
    return;
  }
  auto oldest = std::min_element(entries_.begin(), entries_.end(), [](const Entry& a,
                                                                      const Entry& b) {
    return a.last_used < b.last_used;
  });
  *oldest = std::move(entry);
}

long MemberTransitionCache::hits() const {
  std::lock_guard<std::mutex> lock(mu_);
  return hits_;
}

long MemberTransitionCache::misses() const {
  std::lock_guard<std::mutex> lock(mu_);
  return misses_;
}

NeighborResult SolveLatticeNeighbor(const Aircraft& aircraft, const ProblemOptions& options,
                                    const NominalResult& nominal, const HeadingMember* centre,
                                    const NeighborTask& task,
                                    const NeighborSolveOptions& solve_options,
                                    MemberTransitionCache* cache) {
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
  if (task.heading_index == 0 && centre == nullptr) {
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
  so.apply_last_correction = true;
  auto solver_or = TurningSolver::Create(sys, so);
  if (!solver_or.ok()) return fail(std::string(solver_or.status().message()));
  // The centre's start: the member's (the start rule's altitude), the
  // nominal's state at heading 0.
  const double centre_altitude_ft = task.heading_index == 0 || !std::isfinite(centre->start_altitude_ft)
                                        ? nominal.grid_states[k][kAltitude]
                                        : centre->start_altitude_ft;
  const TurningSolver::Problem centre_problem =
      MemberProblem(nominal, k, psi_deg * kRadPerDeg, centre_altitude_ft);
  if (centre != nullptr && static_cast<int>(tail_phis.size()) != tail.arcs() &&
      (cache == nullptr || !cache->Find(*centre, k, &tail_phis))) {
    // A member from a document (its matrices are not written): integrated
    // here, the same matrices bit for bit as the chain's (the same nodes, a
    // deterministic integrator), so a worker's result equals `gtgen local`'s.
    if (absl::Status st = (*solver_or)->ArcTransitions(centre_problem, tail, &tail_phis);
        !st.ok()) {
      return fail(absl::StrFormat("the centre's arc transition matrices: %s", st.message()));
    }
    if (cache != nullptr) cache->Insert(*centre, k, tail_phis);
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
