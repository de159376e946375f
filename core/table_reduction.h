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
#include "core/heading_lattice.h"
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

// A 3-D job (heading_lattice.h): the symmetric table of the psi = 0 column
// (ReduceToGainTable on the symmetric results, which must all be there) and
// the lattice from the chains and the lattice neighbor results. A lattice
// point whose neighbor solve is missing or did not converge is left out of
// the splines and listed in metadata["lattice"]["failed"] with the solve's
// diagnostics; clipped ones in ["clipped"] with the reason. Quotients:
// du/dx = (u(+dx) - u(-dx)) / 2dx for both lift components; at psi = 0 the
// cross gains du_h/dh, du_h/dgamma are the symmetric system's exact zeros
// and du_v/dh, du_v/dgamma the symmetric table's.
absl::StatusOr<GainTable> ReduceToLatticeTable(const Aircraft& aircraft,
                                               const ProblemOptions& options,
                                               const NominalResult& nominal,
                                               const std::vector<NeighborResult>& results,
                                               const std::vector<HeadingChainResult>& chains);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_TABLE_REDUCTION_H_
