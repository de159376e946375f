// Indirect multiple shooting for the state-Euler system of DESIGN.md §3-4.
//
// Unknowns: lambda(t_0) (3) and the full 6-vector y = (E, h, gamma, lambda_E,
// lambda_h, lambda_gamma) at nodes 1..N-1. Residuals: continuity
// y(t_{j+1}; t_j, y_j) - y_{j+1} at the interior nodes and the terminal
// conditions x(t_f) = x_f. Each arc is integrated by CVODES with forward
// sensitivities with respect to the arc's initial vector, which gives the
// shooting Jacobian to integration accuracy. Damped Newton on the
// block-bordered system (dense LU).
// Tolerances: integration rtol (default 1e-11) with atol = rtol * scale of each
// component; Newton stops when the scaled residual max-norm is < 1e-10 and the
// last damped step is <= 1e-6 (scaled, so that the quadratic convergence puts
// the next change near 1e-12), at most 30 iterations; or when it stagnates
// within 50x of the tolerance (the accuracy of the integrated residual on
// strongly growing arcs), which the report's message says.
#ifndef GTGEN_CORE_SHOOTING_H_
#define GTGEN_CORE_SHOOTING_H_

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/autodiff.h"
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
};
const char* TerminationName(Termination t);

// A multiple-shooting trajectory: node times t_0 < ... < t_N [s] and the node
// vectors y_j at t_0..t_{N-1} (y_N follows by integrating the last arc).
struct ShootingSolution {
  std::vector<double> node_times_s;
  std::vector<Vec6> nodes;
  int arcs() const { return static_cast<int>(node_times_s.size()) - 1; }
};

// Diagnostics of one solve: enough to reproduce or audit it.
struct SolveReport {
  Termination termination = Termination::kMaxIterations;
  std::string message;
  int iterations = 0;
  double residual_norm = 0.0;               // scaled max-norm at the end
  std::vector<double> residual_history;     // scaled max-norm per iteration (incl. initial)
  int worst_node = -1;                      // node (1..N; N = terminal) with the largest residual
  double hamiltonian_drift = 0.0;           // max |H(t_j) - H(t_0)| / max(1, |H(t_0)|) over nodes
  double wall_s = 0.0;
  long rhs_evaluations = 0;
  long jacobian_evaluations = 0;
  long integration_steps = 0;
  bool converged() const { return termination == Termination::kConverged; }
};

struct SolveStatistics {
  int solves = 0;
  std::vector<int> newton_iterations;
  double wall_s = 0.0;
};

// Two-point boundary-value problem on [t_0, t_N] of the solution's node times:
// x(t_0) = x0, x(t_N) = xf; lambda free at both ends.
struct ShootingProblem {
  Eigen::Vector3d x0 = Eigen::Vector3d::Zero();  // (E [ft], h [ft], gamma [rad])
  Eigen::Vector3d xf = Eigen::Vector3d::Zero();
};

struct ShootingOptions {
  double rtol = 1e-11;          // CVODES relative tolerance
  Vec6 scale = Vec6::Ones();    // typical magnitude of each component (atol = rtol * scale)
  int max_iterations = 30;
  double tolerance = 1e-10;     // scaled residual max-norm for convergence
  double min_damping = 1.0 / 1048576.0;
  // Chord steps: keep the factorized Jacobian while each step cuts the
  // residual by kChordContraction or more (trial residuals are then plain
  // integrations, without sensitivities). For solves that start close to the
  // solution (the neighbor solves); the nominal's continuation keeps Newton.
  bool reuse_jacobian = false;
};

// Required residual reduction per chord step before the Jacobian is renewed.
inline constexpr double kChordContraction = 0.1;
// rtol of the chord steps' plain integrations, relative to ShootingOptions::rtol.
inline constexpr double kChordRtolFactor = 0.1;
// Scaled step below which chord iterations stop (with the residual below the
// tolerance): the accuracy a quadratically converging Newton step of 1e-6
// leaves behind.
inline constexpr double kChordStepTolerance = 1e-12;

// Damped Newton on the multiple-shooting system. Not thread-safe (owns one
// CVODES instance); create one per thread. `system` must outlive the solver.
class ShootingSolver {
 public:
  static absl::StatusOr<std::unique_ptr<ShootingSolver>> Create(const StateEulerSystem& system,
                                                               ShootingOptions options);

  // `solution` holds the initial guess (node times fixed, nodes updated) and
  // receives the last iterate. Node 0's state part is overwritten by x0.
  // Non-convergence is reported in the result, never as an exception.
  // `initial_phis` (optional): the transition matrices d y(t_{j+1})/d y(t_j)
  // of the guess's arcs, if already known (a zero matrix: unknown, integrate);
  // they replace the sensitivity integrations of the first Jacobian only.
  SolveReport Solve(const ShootingProblem& problem, ShootingSolution* solution,
                    const std::vector<Mat6>* initial_phis = nullptr);
  // The arcs' transition matrices at `solution` (one sensitivity integration).
  absl::Status ArcTransitions(const ShootingProblem& problem, const ShootingSolution& solution,
                              std::vector<Mat6>* phis);

  // d lambda(t_0) / d x0 at a converged solution, from the implicit-function
  // theorem on the shooting system: dz/dx0 = -F_z^{-1} F_x0.
  // `known_phis` as for Solve (the matrices at `solution`).
  absl::StatusOr<Eigen::Matrix3d> CostateSensitivity(const ShootingProblem& problem,
                                                     const ShootingSolution& solution,
                                                     const std::vector<Mat6>* known_phis = nullptr);

  // y(t) along the solution (integrating from the last node at or before t).
  absl::StatusOr<Vec6> StateAt(const ShootingSolution& solution, double t_s);
  // All internal integration steps of every arc, in time order.
  absl::Status Trajectory(const ShootingSolution& solution,
                          std::vector<std::pair<double, Vec6>>* samples);
  // Integrates one arc: y(t1) from y(t0) = y0, optionally the 6x6 sensitivity.
  absl::Status IntegrateArc(double t0, const Vec6& y0, double t1, Vec6* y1, Mat6* phi);

  const StateEulerSystem& system() const { return *system_; }
  const ShootingOptions& options() const { return options_; }
  // Of both integrators (the sensitivity one and, with reuse_jacobian, the chord one).
  IntegratorStats integrator_stats() const;
  // Arcs whose Jacobian-evaluation integration was served from the cache.
  long arc_cache_hits() const { return arc_cache_hits_; }

 private:
  ShootingSolver() = default;
  // Residual (scaled) and, if jac != nullptr, the scaled Jacobian.
  absl::Status Evaluate(const ShootingProblem& problem, const ShootingSolution& solution,
                        Eigen::VectorXd* residual, Eigen::MatrixXd* jac,
                        std::vector<Mat6>* phis = nullptr,
                        const std::vector<Mat6>* known_phis = nullptr);
  const StateEulerSystem* system_ = nullptr;
  ShootingOptions options_;
  std::unique_ptr<OdeIntegrator> integrator_;
  std::unique_ptr<OdeIntegrator> chord_integrator_;  // plain, rtol * kChordRtolFactor
  // Arcs of the latest Jacobian evaluations (with sensitivities), by index.
  struct CachedArc {
    double t0 = 0.0, t1 = 0.0;
    Vec6 y0 = Vec6::Constant(std::numeric_limits<double>::quiet_NaN());
    Vec6 y1 = Vec6::Zero();
    Mat6 phi = Mat6::Zero();
  };
  std::vector<CachedArc> arc_cache_;
  long arc_cache_hits_ = 0;
  int last_failed_arc_ = -1;  // arc of the last integration failure in Evaluate
};

// Moves nodes to `node_times` (t_0 and t_N kept): each new node is the
// solution integrated from the nearest earlier old node.
absl::Status Remesh(ShootingSolver& solver, const std::vector<double>& node_times,
                    ShootingSolution* solution);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_SHOOTING_H_
