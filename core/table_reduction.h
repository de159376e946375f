// The reduction of a gain-table job: the results of its neighbor tasks at
// every grid point into the gain table (gain_table.h): C_L*, the central
// difference quotients dC_L/dh = (C_L(+dh) - C_L(-dh)) / 2dh and likewise in
// gamma, the agreement digits of the one-sided quotients and the exact
// (implicit-function) gains of the centre tasks, with the job's metadata.
// Thread-safe: a pure function.
#ifndef GTGEN_CORE_TABLE_REDUCTION_H_
#define GTGEN_CORE_TABLE_REDUCTION_H_

#include <vector>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/gain_table.h"
#include "core/problem_options.h"
#include "core/task_results.h"

namespace gtgen::core {

// FAILED_PRECONDITION if a task result is missing or did not converge (the
// message names the grid point and perturbation, says how many attempts were
// made with which strategies and gives the last attempt's diagnostics:
// termination, iterations, residual, worst node). No gain is computed then.
// INVALID_ARGUMENT for a result outside the plan.
absl::StatusOr<GainTable> ReduceToGainTable(const Aircraft& aircraft,
                                            const ProblemOptions& options,
                                            const NominalResult& nominal,
                                            const std::vector<NeighborResult>& results);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_TABLE_REDUCTION_H_
