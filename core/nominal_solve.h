// The nominal task of a gain-table job, for every system (system.h): the
// nominal path (nominal.h; with variable mass continued from it,
// mass_nominal.h), its range, its arcs' transition matrices and the energy
// grid along it (energy_grid.h); or the same taken from an earlier job's
// stored nominal after checking it.
// Thread-safe: reentrant; each solve owns its CVODES memory.
#ifndef GTGEN_CORE_NOMINAL_SOLVE_H_
#define GTGEN_CORE_NOMINAL_SOLVE_H_

#include <string>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/problem_options.h"
#include "core/task_results.h"

namespace gtgen::core {

// `threads`: the threads of each of the nominal's shooting evaluations (its
// arcs are integrated in parallel; the result is bit-identical for any count).
absl::StatusOr<NominalResult> SolveNominal(const Aircraft& aircraft, const ProblemOptions& options,
                                           const ProgressFn& progress = nullptr,
                                           int threads = 1);
// The nominal of `options` from an earlier result of the same aircraft:
// its converged path is checked (its shooting residual, re-integrated for
// this aircraft at these options, within kReuseResidualTolerance, the
// acceptance of the solve that produced it) and completed for this job's grid
// (range, arc transition matrices, grid states), as SolveNominal completes a
// fresh path. For the same aircraft the result equals SolveNominal's bit for
// bit except `statistics` (of this check) and `reused_from`. FAILED_PRECONDITION
// naming the option or the residual if `earlier` is not this problem's
// nominal.
absl::StatusOr<NominalResult> ReuseNominal(const Aircraft& aircraft, const ProblemOptions& options,
                                           const ProblemOptions& earlier_options,
                                           const NominalResult& earlier,
                                           const std::string& reused_from, int threads = 1);
// Scaled residual max-norm up to which a stored nominal path is accepted: the
// shooting tolerance 1e-10 times the noise-floor factor 50 of a converged solve.
inline constexpr double kReuseResidualTolerance = 5e-9;

// Range [ft] x_r(t_N) - x_r(t_0) along a solution of `System` from x0:
// x_r' = V cos(gamma) integrated beside the system, arc by arc (CVODES, rtol).
// Explicitly instantiated for StateEulerSystem and VariableMassSystem.
template <class System>
absl::StatusOr<double> RangeAlong(const System& system,
                                  const ShootingSolutionT<System::kDim>& solution,
                                  const Eigen::Matrix<double, System::kStates, 1>& x0, double rtol,
                                  const Eigen::Matrix<double, System::kDim, 1>& scale);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_NOMINAL_SOLVE_H_
