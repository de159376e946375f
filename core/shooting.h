// Indirect multiple shooting for the state-Euler system of DESIGN.md §3-4.
//
// Unknowns: lambda(t_0) (n = N/2) and the full N-vector y = (x, lambda) at
// nodes 1..N-1 (N = 6: y = (E, h, gamma, lambda_E, lambda_h, lambda_gamma);
// N = 8 with the weight, dynamics.h VariableMassSystem). Residuals: continuity
// y(t_{j+1}; t_j, y_j) - y_{j+1} at the interior nodes and the n terminal
// conditions (x(t_f) = x_f; with the weight, lambda_W(t_f) = 0 instead of a
// final weight). Each arc is integrated by CVODES with forward
// sensitivities with respect to the arc's initial vector, which gives the
// shooting Jacobian to integration accuracy. Damped Newton on the
// block-bordered system (dense LU), or chord steps (reuse_jacobian below).
// Tolerances: integration rtol (default 1e-11) with atol = rtol * scale of each
// component; Newton stops when the scaled residual max-norm is < 1e-10 and the
// last damped step is <= 1e-6 (scaled, so that the quadratic convergence puts
// the next change near 1e-12), at most 30 iterations; or when it stagnates
// within 50x of the tolerance (the accuracy of the integrated residual on
// strongly growing arcs), which the report's message says.
//
// Free parameters (free times). A System may declare kParams = P > 0 extra
// unknowns p (e.g. a free final time and a switch time; core/climb.h
// ClimbShootingSystem). The first kArcParams = A of them enter the arcs'
// right-hand side (time scaling: the arcs run in a normalized time tau,
// dy/dtau = T f(y), and the node times are tau values); CVODES integrates
// the augmented vector (y, p_arc) with dp_arc/dtau = 0, so the same forward
// sensitivities give d y / d p_arc. All P may enter the state at t_0,
// x(t_0) = X0(x0, p) (e.g. after a fixed-control run of length p), and P
// more residual rows g(y(t_0), y(t_N), p) = 0 follow the terminal ones (e.g.
// the transversality condition H(t_N) = -1). Such a System provides, besides
// the members named below:
//   static constexpr int kParams, kArcParams;            // P >= 1, 0 <= A <= P
//   Vec Rhs(const Vec& y, const ArcParams& pa) const;   // dy/dtau
//   void RhsAndJacobian(const Vec& y, const ArcParams& pa, Vec* f, Mat* f_y,
//                       Eigen::Matrix<double, N, A>* f_p) const;
//   absl::Status InitialState(const State& x0, const Params& p, State* x,
//                             Eigen::Matrix<double, n, P>* dx_dp) const;
//   void BoundaryResidual(const Vec& y0, const Vec& yf, const Params& p, Params* g,
//                         Eigen::Matrix<double, P, N>* g_y0,  // derivatives may
//                         Eigen::Matrix<double, P, N>* g_yf,  // be null
//                         Eigen::Matrix<double, P, P>* g_p) const;
//   Params ParamScale() const;       // typical magnitude of p (and atol / rtol of p_arc)
//   Params BoundaryScale() const;    // of the rows g
//   Params ParamLowerBound() const;  // Newton steps stop at 0.9 of the way to it
// (Params = Eigen::Matrix<double, P, 1>, State = Eigen::Matrix<double, n, 1>).
// The unknowns are then (lambda(t_0), y_1..y_{N-1}, p), the residuals
// (continuity, terminal, g); n + P <= N. InitialState and BoundaryResidual
// are called on the solver's thread only. A System without kParams is one
// with P = 0, and compiles to the solver without any of this.
#ifndef GTGEN_CORE_SHOOTING_H_
#define GTGEN_CORE_SHOOTING_H_

#include <algorithm>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/autodiff.h"
#include "core/cancellation.h"
#include "core/dynamics.h"
#include "core/integrator.h"

namespace gtgen::core {

enum class Termination {
  kConverged = 0,
  kMaxIterations,
  kIntegratorFailure,
  kNanDetected,
  kInfeasible,        // lambda_E >= 0 (not a minimum of H), or singular Jacobian
  kLineSearchFailed,
  kCancelled,         // the options' Cancellation was set (core/cancellation.h)
};
const char* TerminationName(Termination t);
// The termination TerminationName gives `name`; nullopt for any other.
std::optional<Termination> TerminationFromName(std::string_view name);

// A multiple-shooting trajectory: node times t_0 < ... < t_N [s] and the node
// vectors y_j at t_0..t_{N-1} (y_N follows by integrating the last arc).
// Templated on the size N of y (6: StateEulerSystem, 8: VariableMassSystem).
template <int N>
struct ShootingSolutionT {
  std::vector<double> node_times_s;
  std::vector<Eigen::Matrix<double, N, 1>> nodes;
  int arcs() const { return static_cast<int>(node_times_s.size()) - 1; }
};
using ShootingSolution = ShootingSolutionT<6>;
using ShootingSolution8 = ShootingSolutionT<8>;

// The same with the P free parameters of a System with kParams = P > 0 (node
// times then in the system's normalized arc time, see above).
template <int N, int P>
struct ParametricShootingSolutionT : ShootingSolutionT<N> {
  Eigen::Matrix<double, P, 1> params = Eigen::Matrix<double, P, 1>::Zero();
};

// kParams and kArcParams of a System, 0 if it declares none.
template <class System, class = void>
struct ShootingParamsOf {
  static constexpr int kParams = 0;
  static constexpr int kArcParams = 0;
};
template <class System>
struct ShootingParamsOf<System, std::void_t<decltype(System::kParams)>> {
  static constexpr int kParams = System::kParams;
  static constexpr int kArcParams = System::kArcParams;
};

// Diagnostics of one solve: enough to reproduce or audit it.
struct SolveReport {
  Termination termination = Termination::kMaxIterations;
  std::string message;
  int iterations = 0;
  double residual_norm = 0.0;               // scaled max-norm at the end
  std::vector<double> residual_history;     // scaled max-norm per iteration (incl. initial)
  std::vector<double> damping_history;      // accepted damping factor alpha per iteration
  std::vector<double> step_history;         // scaled max-norm of the accepted step per iteration
  int rejected_trials = 0;                  // line-search trials rejected
  int worst_node = -1;                      // node (1..N; N = terminal) with the largest residual
  int worst_residual = -1;                  // its index in the residual vector
  double hamiltonian_drift = 0.0;           // max |H(t_j) - H(t_0)| / max(1, |H(t_0)|) over nodes
  double wall_s = 0.0;
  long rhs_evaluations = 0;
  long jacobian_evaluations = 0;
  long integration_steps = 0;
  bool converged() const { return termination == Termination::kConverged; }
};
// "<termination> after N iterations, residual R (worst node K): <message>".
std::string DescribeSolve(const SolveReport& report);

struct SolveStatistics {
  int solves = 0;
  std::vector<int> newton_iterations;
  double wall_s = 0.0;
};

// Two-point boundary-value problem on [t_0, t_N] of the solution's node times:
// x(t_0) = x0 (the n = N/2 states), lambda(t_0) free; at t_N the components
// System::kTerminalIndex of y equal xf: for StateEulerSystem x(t_N) = xf,
// lambda free; for VariableMassSystem (E, h, gamma)(t_N) = xf[0..2] and
// lambda_W(t_N) = xf[3] (0: final weight free).
template <int n>
struct ShootingProblemT {
  Eigen::Matrix<double, n, 1> x0 = Eigen::Matrix<double, n, 1>::Zero();
  Eigen::Matrix<double, n, 1> xf = Eigen::Matrix<double, n, 1>::Zero();
};
using ShootingProblem = ShootingProblemT<3>;   // x = (E [ft], h [ft], gamma [rad])
using ShootingProblem8 = ShootingProblemT<4>;  // x = (E, h, gamma, W [lbf])

// Required residual reduction per chord step before the Jacobian is renewed.
inline constexpr double kChordContraction = 0.1;
// The same with Broyden updates (ShootingOptions::broyden): the first steps
// from a distant Jacobian contract poorly while the updates learn it.
inline constexpr double kBroydenContraction = 0.5;
// rtol of the chord steps' plain integrations, whatever ShootingOptions::rtol
// (atol = kChordRtol * scale); CVODES refuses accuracy near the unit
// round-off, 2.2e-16. The root of a chord solve is that of these residuals,
// and they must be this tight: a quotient of two neighbor solves divides
// their integration errors by 2 delta_h. Plain integrations at rtol/10 cost
// the gains 1.5 digits, and at 1e-4 rtol the residual of the longest tails
// stalled near 1e-9 for rtol 1e-7; at 1e-15 the gains are as good as Newton's
// sensitivity-controlled ones (docs/benchmarks.md). ShootingOptions::rtol
// stays that of the sensitivity integrations (the Jacobians). With Adams
// methods of high order the tight tolerance costs few extra steps.
inline constexpr double kChordRtol = 1e-15;
// Chord steps converge linearly: they stop when the residual is below the
// tolerance, contracts (theta = this residual / the previous one < 1/2) and
// the estimated error of the iterate, theta / (1 - theta) times the last
// scaled step, is at most kChordErrorTolerance -- the change that Newton's
// stop (last step <= 1e-6, quadratic) expects next. Or at the integration
// noise floor by the stagnation test (two iterations without halving the
// residual): below the tolerance a poor contraction is that noise, not a
// stale Jacobian, so the Jacobian is not renewed there.
inline constexpr double kChordErrorTolerance = 1e-12;
// ShootingOptions::coarse_rtol: a residual integrated at the coarse rtol is
// trusted only above this (scaled max-norm). At rtol 1e-11 a residual's
// integration noise is up to about 2e-9 (the nominal's tails, converged at
// rtol 1e-11, have residuals of 1e-11 to 2e-9 against the 3-D problem
// integrated at 1e-15), so above 1e-7 it is within 2 % of the residual.
inline constexpr double kCoarseChordResidual = 1e-7;

template <int N>
struct ShootingOptionsT {
  using Vec = Eigen::Matrix<double, N, 1>;
  double rtol = 1e-11;          // CVODES relative tolerance
  Vec scale = Vec::Ones();      // typical magnitude of each component (atol = rtol * scale)
  int max_iterations = 30;
  double tolerance = 1e-10;     // scaled residual max-norm for convergence
  double min_damping = 1.0 / 1048576.0;
  // Newton's backtracking (without reuse_jacobian): the first trial of an
  // iteration is a full evaluation (residual and Jacobian, i.e. sensitivity
  // integrations), and by default so is each shorter trial after it. With
  // plain_backtracking, a shorter trial is first a plain integration at rtol
  // (no sensitivities): rejected on it, it costs that only; passing it, the
  // trial is evaluated in full and the acceptance test applied again to the
  // full residual. The iterates and their residuals are those of the default
  // unless the two integrations' residuals fall on either side of the
  // acceptance threshold (they differ by the integration error). For solves
  // that start far from the solution and backtrack often (the minimum-time
  // climb from its energy-state guess, core/climb.cc); a trial accepted after
  // backtracking then costs one plain integration more.
  bool plain_backtracking = false;
  // Chord steps: keep the factorized Jacobian while each step cuts the
  // residual by kChordContraction or more; trial residuals are then plain
  // integrations (no sensitivities) at the tight chord rtol below. For solves
  // that start close to the solution (the neighbor solves of the gain
  // tables); the nominal's continuation keeps Newton.
  bool reuse_jacobian = false;
  // The chord steps' plain integrations: rtol (atol = chord_rtol * scale),
  // and the stop on the iterate's estimated error (above). The defaults are
  // what the quotients of the neighbor solves need; a solve that only screens
  // a path (the psi_max search of the 3-D lattice: is there an energy fall of
  // 1e-2 ft?) may take looser ones.
  double chord_rtol = kChordRtol;
  double chord_error_tolerance = kChordErrorTolerance;
  // Chord steps far from the root: a trial whose residual is expected (the
  // current one times the last contraction, or kChordContraction /
  // kBroydenContraction at the first step) above kCoarseChordResidual is
  // integrated at coarse_rtol instead of chord_rtol (plain, atol =
  // coarse_rtol * scale; at 1e-11 about half the cost of 1e-15). A trial
  // found below kCoarseChordResidual after all is integrated again at
  // chord_rtol, so every residual at or below it -- all that the stop tests
  // and the last correction see -- is a chord_rtol one. The root is the same
  // (the chord_rtol residuals'); only the path to it changes. 0: off.
  double coarse_rtol = 0.0;
  // Chord steps with good Broyden updates (C. T. Kelley, Iterative Methods
  // for Linear and Nonlinear Equations, SIAM 1995, section 7.3): each
  // accepted full step updates the factorized Jacobian by rank one, so a
  // Jacobian taken at a farther point (the last member of a continuation in
  // heading) still converges superlinearly; it is renewed only when a step
  // fails to cut the residual by kBroydenContraction. Off: plain chord steps.
  bool broyden = false;
  // Chord steps: stop with the last correction applied but not integrated.
  // When the iterate's residual is below the tolerance and contracted
  // (theta = it / the previous one < 1/2), the next chord step dz has the
  // error estimate theta / (1 - theta) |dz| of the linear convergence (the
  // contraction observed is the next step's too); at most
  // chord_error_tolerance, z + dz is the solution, without the integration
  // that would only confirm it (a neighbor solve of the 3-D lattice: one
  // full integration in two). The iterate is the one the default stops at
  // when that integration would pass its test; the residual reported is that
  // of z, the last one integrated, and the correction is not counted among
  // the iterations (each of which integrates its iterate). Off: every
  // accepted iterate is integrated.
  bool apply_last_correction = false;
  // Arcs of one residual/Jacobian evaluation integrated on this many threads
  // (each with its own CVODES instances). Every arc is integrated exactly as
  // on one thread, so results are bit-identical for any count. For long
  // multiple-shooting solves (the nominal path); short ones keep 1.
  int threads = 1;
  // Checked before each Newton iteration (Termination::kCancelled) and by
  // every integration (IntegratorOptions::cancel). Null: the flag in scope on
  // the thread calling Create (core/cancellation.h), possibly none. Must
  // outlive the solver. Never changes a result that is not cancelled.
  const Cancellation* cancel = nullptr;
};
using ShootingOptions = ShootingOptionsT<6>;
using ShootingOptions8 = ShootingOptionsT<8>;

// Largest ShootingOptions::threads (callers with a larger thread budget clamp).
inline constexpr int kMaxShootingThreads = 64;

// Damped Newton on the multiple-shooting system of `System` (StateEulerSystem
// or VariableMassSystem; explicitly instantiated for both in shooting.cc).
// Not thread-safe (owns its CVODES instances); create one per thread. With
// Options::threads > 1 each evaluation runs its arcs on that many threads of
// its own. `system` must outlive the solver (and is shared by those threads:
// the systems are immutable).
template <class System>
class ShootingSolverT {
 public:
  static constexpr int N = System::kDim;
  static constexpr int n = System::kStates;
  static constexpr int P = ShootingParamsOf<System>::kParams;     // free parameters
  static constexpr int A = ShootingParamsOf<System>::kArcParams;  // of them in the arcs
  static_assert(A >= 0 && A <= P && n + P <= N, "shooting: bad parameter counts");
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  using Params = Eigen::Matrix<double, P, 1>;
  using ArcParams = Eigen::Matrix<double, A, 1>;
  using Solution = std::conditional_t<P == 0, ShootingSolutionT<N>, ParametricShootingSolutionT<N, P>>;
  using Problem = ShootingProblemT<n>;
  using Options = ShootingOptionsT<N>;
  using StateMatrix = Eigen::Matrix<double, n, n>;

  static absl::StatusOr<std::unique_ptr<ShootingSolverT>> Create(const System& system,
                                                                Options options);

  // `solution` holds the initial guess (node times fixed, nodes updated) and
  // receives the last iterate. Node 0's state part is overwritten by x0.
  // Non-convergence is reported in the result, never as an exception.
  // `initial_phis` (optional): the transition matrices d y(t_{j+1})/d y(t_j)
  // of the guess's arcs, if already known (a zero matrix: unknown, integrate);
  // they replace the sensitivity integrations of the first Jacobian only.
  // `known_arcs_converged`: the arcs with a known matrix are those of a
  // converged solution (their conditions hold to its tolerance), so the first
  // evaluation takes their residual rows as zero instead of integrating them
  // (the neighbor solves: arcs of the nominal's tail, only the first one
  // perturbed). The trials integrate every arc, so the root is unchanged.
  SolveReport Solve(const Problem& problem, Solution* solution,
                    const std::vector<Mat>* initial_phis = nullptr,
                    bool known_arcs_converged = false);
  // The arcs' transition matrices at `solution` (one sensitivity integration).
  absl::Status ArcTransitions(const Problem& problem, const Solution& solution,
                              std::vector<Mat>* phis);
  // The scaled residual max-norm at `solution`: every arc integrated as a
  // chord trial is (at chord_rtol with reuse_jacobian, else at rtol).
  absl::StatusOr<double> ResidualNorm(const Problem& problem, const Solution& solution);

  // d lambda(t_0) / d x0 at a converged solution, from the implicit-function
  // theorem on the shooting system: dz/dx0 = -F_z^{-1} F_x0.
  // `known_phis` as for Solve (the matrices at `solution`). UNIMPLEMENTED
  // for a System with free parameters.
  absl::StatusOr<StateMatrix> CostateSensitivity(
      const Problem& problem, const Solution& solution,
      const std::vector<Mat>* known_phis = nullptr);
  // The same theorem for every unknown: dz/dx0 = -F_z^{-1} F_x0 in scaled
  // units, column c per unit of x0[c] / scale[c] (z as Unknowns packs it),
  // so a converged solution moved to the start x0 + dx0 is to first order
  // SetUnknowns(z + dz/dx0 * (dx0 ./ scale)). UNIMPLEMENTED with free
  // parameters.
  absl::StatusOr<Eigen::MatrixXd> UnknownsSensitivity(
      const Problem& problem, const Solution& solution,
      const std::vector<Mat>* known_phis = nullptr);
  // d lambda(t_0) / d x0 (CostateSensitivity's value) from UnknownsSensitivity's.
  StateMatrix CostateSensitivityOf(const Eigen::MatrixXd& unknowns_sensitivity) const;

  // y(t) along the solution (integrating from the last node at or before t).
  absl::StatusOr<Vec> StateAt(const Solution& solution, double t_s);
  // y(t_N): the last arc integrated from its node.
  absl::StatusOr<Vec> FinalState(const Solution& solution);
  // All internal integration steps of every arc, in time order.
  absl::Status Trajectory(const Solution& solution, std::vector<std::pair<double, Vec>>* samples);
  // Integrates one arc: y(t1) from y(t0) = y0, optionally the NxN sensitivity;
  // `arc_params` are p_arc of a System with kArcParams > 0 (else empty).
  absl::Status IntegrateArc(double t0, const Vec& y0, double t1, Vec* y1, Mat* phi,
                            const ArcParams& arc_params = ArcParams());

  // The scaled residual and, if `jacobian` is not null, the scaled Jacobian of
  // the shooting system at `solution` (rows and unknowns as in the header
  // comment); and the scaled unknown vector of a solution, and back (node 0's
  // state part is left alone). For derivative checks (ShootingJacobianError).
  absl::Status ResidualAndJacobian(const Problem& problem, const Solution& solution,
                                   Eigen::VectorXd* residual, Eigen::MatrixXd* jacobian);
  Eigen::VectorXd Unknowns(const Solution& solution) const;
  void SetUnknowns(const Eigen::VectorXd& z, Solution* solution) const;

  const System& system() const { return *system_; }
  const Options& options() const { return options_; }
  // Of all integrators (the sensitivity ones and, with reuse_jacobian, the
  // chord ones; one of each per thread).
  IntegratorStats integrator_stats() const;
  // Arcs whose Jacobian-evaluation integration was served from the cache.
  long arc_cache_hits() const { return arc_cache_hits_; }

 private:
  ShootingSolverT() = default;
  // Residual (scaled) and, if jac != nullptr, the scaled Jacobian.
  // A chord step's trial residual (Options::coarse_rtol): at coarse_rtol when
  // `expected_norm` is above kCoarseChordResidual and the result is too,
  // else at chord_rtol.
  absl::Status ChordTrial(const Problem& problem, const Solution& trial, double expected_norm,
                          Eigen::VectorXd* f);
  absl::Status Evaluate(const Problem& problem, const Solution& solution,
                        Eigen::VectorXd* residual, Eigen::MatrixXd* jac,
                        std::vector<Mat>* phis = nullptr,
                        const std::vector<Mat>* known_phis = nullptr,
                        bool known_converged = false);
  using ArcParamMat = Eigen::Matrix<double, N, A>;  // d y(t_{j+1}) / d p_arc
  using StateVec = Eigen::Matrix<double, n, 1>;
  using StateParamMat = Eigen::Matrix<double, n, P>;
  // Fills the params' part of the residual and Jacobian (free parameters).
  void ParamColumns(int j, bool last, int rows, const Mat& phi, const ArcParamMat& phi_p,
                    const StateParamMat& dx0_dp, Eigen::MatrixXd* jac) const;
  void BoundaryRows(const Solution& solution, const Vec& y0, const Vec& yf, const Mat& phi_last,
                    const ArcParamMat& phi_p_last, const StateParamMat& dx0_dp,
                    Eigen::VectorXd* residual, Eigen::MatrixXd* jac) const;
  // Longest fraction (<= 1) of the scaled step dz keeping p above its bound.
  double StepToBounds(const Eigen::VectorXd& z, const Eigen::VectorXd& dz) const;
  // Node 0's state part: x0, or X0(x0, p) with free parameters.
  absl::Status SetInitialState(const Problem& problem, Solution* solution) const;
  static ArcParams ArcParamsOf(const Solution& solution);
  const System* system_ = nullptr;
  Options options_;
  // Integrates on `integrator` (lane 0's or another thread's); `phi_p`
  // (with phi, and kArcParams > 0) receives d y1 / d p_arc.
  static absl::Status IntegrateArcOn(OdeIntegrator& integrator, double t0, const Vec& y0,
                                     double t1, Vec* y1, Mat* phi,
                                     const ArcParams& arc_params = ArcParams(),
                                     ArcParamMat* phi_p = nullptr);
  std::unique_ptr<OdeIntegrator> integrator_;
  std::unique_ptr<OdeIntegrator> chord_integrator_;  // plain, at kChordRtol
  std::unique_ptr<OdeIntegrator> coarse_integrator_;  // plain, at Options::coarse_rtol
  // Options::threads - 1 more of each, for the other threads of Evaluate.
  std::vector<std::unique_ptr<OdeIntegrator>> lane_integrators_;
  std::vector<std::unique_ptr<OdeIntegrator>> lane_chord_integrators_;
  std::vector<std::unique_ptr<OdeIntegrator>> lane_coarse_integrators_;
  // Evaluate's plain integrations (no Jacobian) at Options::coarse_rtol
  // instead of chord_rtol: set by Solve for one trial.
  bool coarse_trial_ = false;
  // Arcs of the latest Jacobian evaluations (with sensitivities), by index.
  struct CachedArc {
    double t0 = 0.0, t1 = 0.0;
    Vec y0 = Vec::Constant(std::numeric_limits<double>::quiet_NaN());
    Vec y1 = Vec::Zero();
    Mat phi = Mat::Zero();
    ArcParams arc_params = ArcParams::Zero();
    ArcParamMat phi_p = ArcParamMat::Zero();
  };
  std::vector<CachedArc> arc_cache_;
  long arc_cache_hits_ = 0;
  int last_failed_arc_ = -1;  // arc of the last integration failure in Evaluate
};

using ShootingSolver = ShootingSolverT<StateEulerSystem>;
using MassShootingSolver = ShootingSolverT<VariableMassSystem>;

// Moves nodes to `node_times` (t_0 and t_N kept): each new node is the
// solution integrated from the nearest earlier old node.
template <class System>
absl::Status Remesh(ShootingSolverT<System>& solver, const std::vector<double>& node_times,
                    typename ShootingSolverT<System>::Solution* solution);

// Largest difference, over the columns k >= first_column of the scaled
// shooting Jacobian at `solution`, between the solver's column and central
// differences of its scaled residual with scaled step `step`, relative to the
// column's max-norm (absolute below 1). For tests: every derivative checked.
template <class System>
absl::StatusOr<double> ShootingJacobianError(ShootingSolverT<System>& solver,
                                             const typename ShootingSolverT<System>::Problem& problem,
                                             const typename ShootingSolverT<System>::Solution& solution,
                                             double step, int first_column = 0) {
  Eigen::VectorXd r, rp, rm;
  Eigen::MatrixXd jac;
  if (absl::Status st = solver.ResidualAndJacobian(problem, solution, &r, &jac); !st.ok()) {
    return st;
  }
  const Eigen::VectorXd z = solver.Unknowns(solution);
  double worst = 0.0;
  for (int k = first_column; k < z.size(); ++k) {
    auto s = solution;
    Eigen::VectorXd zk = z;
    zk[k] += step;
    solver.SetUnknowns(zk, &s);
    if (absl::Status st = solver.ResidualAndJacobian(problem, s, &rp, nullptr); !st.ok()) return st;
    zk[k] -= 2.0 * step;
    solver.SetUnknowns(zk, &s);
    if (absl::Status st = solver.ResidualAndJacobian(problem, s, &rm, nullptr); !st.ok()) return st;
    const Eigen::VectorXd column = (rp - rm) / (2.0 * step);
    worst = std::max(worst, (column - jac.col(k)).cwiseAbs().maxCoeff() /
                                std::max(1.0, jac.col(k).cwiseAbs().maxCoeff()));
  }
  return worst;
}

}  // namespace gtgen::core

#endif  // GTGEN_CORE_SHOOTING_H_
