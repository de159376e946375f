// The in-process executor of a gain-table job (`gtgen local`): the nominal
// task, then every neighbor task on `threads` threads, then the reduction;
// the same stages the coordinator hands to workers, so the table is the same.
// Thread-safe: reentrant.
#ifndef GTGEN_CORE_RUN_LOCAL_H_
#define GTGEN_CORE_RUN_LOCAL_H_

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/gain_table.h"
#include "core/problem_options.h"
#include "core/task_results.h"

namespace gtgen::core {

absl::StatusOr<GainTable> RunLocal(const Aircraft& aircraft, const ProblemOptions& options,
                                   int threads, const ProgressFn& progress = nullptr);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_RUN_LOCAL_H_
