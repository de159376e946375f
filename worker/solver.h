// What a worker runs on a leased task, behind an interface so that the worker
// loop is tested without the numerics; CoreSolver (core_solver.h) is the
// production implementation.
#ifndef GTGEN_WORKER_SOLVER_H_
#define GTGEN_WORKER_SOLVER_H_

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "proto/conversion.h"
#include "proto/gtgen.pb.h"

namespace gtgen::worker {

class TaskSolver {
 public:
  virtual ~TaskSolver() = default;
  // The result document (core::ToJson of NominalResult / NeighborResult). A
  // solve that does not converge is a result, not an error. An error status
  // means the task cannot be solved: the worker reports FailTask, permanent
  // unless the code is UNAVAILABLE, RESOURCE_EXHAUSTED, ABORTED or
  // DEADLINE_EXCEEDED. Called from several threads at once.
  virtual absl::StatusOr<std::string> Solve(const v1::Task& task,
                                            const v1::JobContext& context) = 0;
  // The summary sent with a neighbor result of `task` (TaskResult.summary),
  // so that the coordinator stores the result without parsing it; nullopt:
  // none (a nominal or heading-chain result; the coordinator reads those
  // whole). The default reads it from the document. Called from several
  // threads at once.
  virtual std::optional<v1::ResultSummary> Summarize(const v1::Task& task,
                                                     const std::string& result_json) {
    if (task.kind() != v1::TASK_KIND_NEIGHBOR) return std::nullopt;
    return proto::ResultSummaryOfDocument(result_json);
  }
};

}  // namespace gtgen::worker

#endif  // GTGEN_WORKER_SOLVER_H_
