// JobNumerics on the numerical core (core/neighbor_solve.h, core/table_reduction.h): the production planner
// of the coordinator. Thread-safe: stateless; every call parses its inputs.
#ifndef GTGEN_SERVER_CORE_JOB_NUMERICS_H_
#define GTGEN_SERVER_CORE_JOB_NUMERICS_H_

#include <string_view>

#include "core/task_results.h"
#include "server/job_numerics.h"

namespace gtgen::server {

// A stored neighbor result must be of its task (grid point, heading,
// perturbation) and agree with the `converged` it was stored with: a result
// sent with its summary (TaskResult.summary) is stored without being read,
// so BuildTable checks each one so. INVALID_ARGUMENT "job J, task T:
// result_json: <field>=..., but the task is ..." otherwise (`what` names
// what was read: "result_json", or "reduction record" for the summary the
// result was stored with).
absl::Status CheckStoredNeighborResult(const storage::TaskRecord& task, bool stored_converged,
                                       const core::NeighborResult& result,
                                       std::string_view what = "result_json");

class CoreJobNumerics : public JobNumerics {
 public:
  absl::StatusOr<ValidatedJob> Validate(const std::optional<std::string>& builtin_name,
                                        const core::AircraftDocument* document,
                                        const core::ProblemOptions& options) override;
  absl::StatusOr<core::ProblemOptions> ParseOptions(const std::string& options_json) override;
  absl::StatusOr<storage::SolutionRecord> Summarize(const storage::TaskRecord& task,
                                                    const std::string& result_json) override;
  absl::StatusOr<PlannedNeighbors> PlanNeighbors(const storage::TaskRecord& nominal_task,
                                                 const std::string& nominal_json,
                                                 const std::string& options_json) override;
  absl::StatusOr<NominalCompletion> SummarizeNominal(const storage::TaskRecord& task,
                                                     const std::string& result_json,
                                                     const std::string& options_json) override;
  bool PlansAfter(const storage::TaskRecord& task) const override;
  absl::StatusOr<std::vector<storage::NewTask>> PlanAfterTask(
      const storage::TaskRecord& task, const std::string& result_json) override;
  absl::StatusOr<ReducedTable> BuildTable(const storage::JobInputs& inputs) override;
  absl::StatusOr<std::shared_ptr<const TableView>> LoadTable(
      const std::string& table_json) override;

 private:
  // The neighbor tasks after this nominal of the job with these options.
  absl::StatusOr<PlannedNeighbors> PlanAfter(const core::NominalResult& nominal,
                                             const std::string& options_json);
};

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_CORE_JOB_NUMERICS_H_
