// Exact table values anywhere on a converged nominal (issue 15).
//
// At a time t on the nominal y*(t) = (x*, lambda*)(t) of System
// (StateEulerSystem, VariableMassSystem, or any system of the shape
// shooting.h expects), the tail problem from x*(t) with the same terminal
// conditions and remaining time t_f - t is solved by the nominal's own tail
// (the system is autonomous). Its exact gains are those of the implicit-
// function theorem on that tail problem:
//   S(t) = d lambda(t) / d x(t),
//   dC_L/dh = dC_L/dh|_y + dC_L/dlambda . S(:, h),  likewise gamma,
// the same linear system CostateSensitivity solves on the tail's shooting
// system (pipeline.h kCenter task), solved here by a backward sweep:
//   M_N = P                      (rows kTerminalIndex of the identity: the
//                                  fixed components of y(t_f)),
//   M_j = orth(M_{j+1} Phi_j),   Phi_j = d y(t_{j+1}) / d y(t_j) of arc j
//                                  (NominalResult::arc_transitions),
// where orth() orthonormalizes the n rows (QR; a change of basis of the row
// space, which is all the condition M dy = 0 depends on). A perturbation
// dy(t_j) keeps the terminal conditions exactly when M_j dy(t_j) = 0; with
// M = [M_x M_lambda], S = -M_lambda^{-1} M_x. Inside arc j, M(t) =
// M_{j+1} Phi(t_{j+1}, t), one sensitivity integration from t to the next
// node. The orthonormalization keeps the rows from aligning with the most
// unstable direction over the long tails (the state-Euler system is
// violently unstable: the product of the arcs' matrices is not formed).
//
// h and gamma are components kAltitude = 1 and kPathAngle = 2 of x in every
// system (dynamics.h layouts).
//
// Agreement with the kCenter task's gains (exact_gains_test.cc): the two
// differ only by the first arc (integrated here from t to the next node, there
// from t to the next node at least 0.25 s away, on the neighbor solve's
// converged tail instead of the nominal's).
//
// Not thread-safe (owns a shooting solver's CVODES memory); one per thread.
// `system` must outlive the object.
#ifndef GTGEN_CORE_EXACT_GAINS_H_
#define GTGEN_CORE_EXACT_GAINS_H_

#include <memory>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/shooting.h"

namespace gtgen::core {

template <class System>
class NominalGainsT {
 public:
  static constexpr int N = System::kDim;
  static constexpr int n = System::kStates;
  using Solver = ShootingSolverT<System>;
  using Vec = typename Solver::Vec;
  using Mat = typename Solver::Mat;
  using Solution = typename Solver::Solution;
  using StateMatrix = Eigen::Matrix<double, n, n>;
  using Constraint = Eigen::Matrix<double, n, N>;

  // The table values at one time on the nominal.
  struct Point {
    double time_s = 0.0;
    Vec y = Vec::Zero();            // (x, lambda) on the nominal
    double cl = 0.0;                // optimal C_L at y
    double dcl_dh_per_ft = 0.0;     // exact gains of the tail problem from x(t)
    double dcl_dgamma_per_rad = 0.0;
    StateMatrix dlambda_dx = StateMatrix::Zero();  // S(t) (columns: the states x)
  };

  // `solution`: the converged nominal (node 0's state part replaced by
  // `x0`); `transitions`: one matrix per arc at `solution` (empty: integrated
  // here by one sensitivity integration); `options`: the nominal's (rtol and
  // scale; the partial arcs are integrated with them). INVALID_ARGUMENT if the
  // transitions are not one per arc; the integrator's error if integrating
  // fails; INTERNAL if the sweep meets a singular M_lambda.
  static absl::StatusOr<std::unique_ptr<NominalGainsT>> Create(
      const System& system, Solution solution,
      const Eigen::Matrix<double, n, 1>& x0, std::vector<Mat> transitions,
      const typename Solver::Options& options);

  // The values at t_s in [t_0, t_N) of the nominal: y(t) from the last node
  // at or before t (Solver::StateAt), M(t) from the sweep. OUT_OF_RANGE
  // outside [t_0, t_N).
  absl::StatusOr<Point> At(double t_s);
  // y(t) alone (no sensitivity integration).
  absl::StatusOr<Vec> StateAt(double t_s);
  // Every integration step of the nominal (Solver::Trajectory).
  absl::Status Trajectory(std::vector<std::pair<double, Vec>>* samples) {
    return solver_->Trajectory(solution_, samples);
  }

  // M_j at node j = 0..arcs (orthonormal rows), for tests.
  const std::vector<Constraint>& node_constraints() const { return node_constraints_; }
  const Solution& solution() const { return solution_; }
  const System& system() const { return solver_->system(); }
  // Sensitivity integrations made by At (one per call off a node).
  long partial_arc_integrations() const { return partial_arc_integrations_; }

 private:
  NominalGainsT() = default;
  absl::StatusOr<Point> FromConstraint(double t_s, const Vec& y, const Constraint& m) const;
  std::unique_ptr<Solver> solver_;
  Solution solution_;
  std::vector<Constraint> node_constraints_;
  long partial_arc_integrations_ = 0;
};

using NominalGains = NominalGainsT<StateEulerSystem>;
using MassNominalGains = NominalGainsT<VariableMassSystem>;

}  // namespace gtgen::core

#endif  // GTGEN_CORE_EXACT_GAINS_H_
