// What the coordinator needs from the numerical core, behind one interface so
// that the task state machine is tested with fabricated JSON payloads and the
// production build plugs in the core (CoreJobNumerics, core_job_numerics.h). The
// planner itself lives in the core (core/neighbor_solve.h PlanNeighborTasks,
// core/table_reduction.h ReduceToGainTable): this interface only adapts its
// JSON documents to storage records.
// Implementations must be thread-safe (the coordinator calls them from gRPC
// handler threads).
#ifndef GTGEN_SERVER_JOB_NUMERICS_H_
#define GTGEN_SERVER_JOB_NUMERICS_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/gain_table.h"
#include "core/problem_options.h"
#include "core/task_results.h"
#include "storage/store.h"

namespace gtgen::server {

// A submission after validation, ready to store.
struct ValidatedJob {
  storage::AircraftRecord aircraft;
  std::string options_json;               // core::ToJson(ProblemOptions) of the normalized options
  int tasks_planned = 0;                  // nominal(s) + 5 per grid point and heading
  std::vector<storage::NewTask> initial_tasks;  // the nominal task(s)
};

struct PlannedNeighbors {
  std::vector<storage::NewTask> tasks;
  std::string grid_json;  // {"energy_to_go_ft": [...], "heading_to_go_deg": [...]}
};

// A finished nominal: its solutions-table row and, when it converged, the
// neighbor tasks it plans (or why they could not be planned).
struct NominalCompletion {
  storage::SolutionRecord summary;
  std::optional<absl::StatusOr<PlannedNeighbors>> plan;  // unset: not converged
};

struct ReducedTable {
  std::string table_json;  // core::GainTable::ToJson().dump()
  std::vector<storage::GainPointRecord> points;
  // Gain points whose one-sided quotients agree to < 2 digits (the table's
  // "low_agreement" records); logged by the coordinator.
  int low_agreement_points = 0;
};

// A parsed gain table. Thread-safe: immutable.
class TableView {
 public:
  virtual ~TableView() = default;
  // OUT_OF_RANGE with the valid range outside the table.
  virtual absl::StatusOr<core::GainQuery> Query(double energy_to_go_ft,
                                                double heading_to_go_deg) const = 0;
  virtual std::string ToCsv() const = 0;
};

class JobNumerics {
 public:
  virtual ~JobNumerics() = default;
  // Exactly one of builtin_name / document is set. INVALID_ARGUMENT naming the
  // field (options) or the file and field (aircraft); NOT_FOUND for an unknown
  // built-in aircraft (Coordinator::SubmitJob answers INVALID_ARGUMENT for it).
  virtual absl::StatusOr<ValidatedJob> Validate(const std::optional<std::string>& builtin_name,
                                                const core::AircraftDocument* document,
                                                const core::ProblemOptions& options) = 0;
  virtual absl::StatusOr<core::ProblemOptions> ParseOptions(const std::string& options_json) = 0;
  // The solutions-table row of a result of `task`; INVALID_ARGUMENT if the
  // JSON is not a result of the task's kind, or (a neighbor result) says it
  // solves another grid point or perturbation than the task's (the message
  // names the field: task.grid_index, task.perturbation).
  virtual absl::StatusOr<storage::SolutionRecord> Summarize(const storage::TaskRecord& task,
                                                            const std::string& result_json) = 0;
  // The neighbor tasks of a finished nominal (core::PlanTasksAfterNominal)
  // of the job with these options.
  virtual absl::StatusOr<PlannedNeighbors> PlanNeighbors(const storage::TaskRecord& nominal_task,
                                                         const std::string& nominal_json,
                                                         const std::string& options_json) = 0;
  // Summarize and, if the nominal converged, PlanNeighbors of a nominal
  // task's result; the errors are Summarize's (the plan's are in `plan`).
  // CoreJobNumerics reads the document once for both (about 1 MB for a
  // 2000-point grid).
  virtual absl::StatusOr<NominalCompletion> SummarizeNominal(const storage::TaskRecord& task,
                                                             const std::string& result_json,
                                                             const std::string& options_json) {
    absl::StatusOr<storage::SolutionRecord> summary = Summarize(task, result_json);
    if (!summary.ok()) return summary.status();
    NominalCompletion out;
    out.summary = *std::move(summary);
    if (out.summary.converged) out.plan = PlanNeighbors(task, result_json, options_json);
    return out;
  }
  // True if a finished task of this kind may plan further tasks (a 3-D
  // job's heading chain: its members' neighbor tasks; core/heading_lattice.h).
  virtual bool PlansAfter(const storage::TaskRecord& task) const {
    (void)task;
    return false;
  }
  // The tasks a finished neighbor task makes possible (empty for most).
  virtual absl::StatusOr<std::vector<storage::NewTask>> PlanAfterTask(
      const storage::TaskRecord& task, const std::string& result_json) {
    (void)task;
    (void)result_json;
    return std::vector<storage::NewTask>();
  }
  // core::ReduceToGainTable on the stored results; FAILED_PRECONDITION naming the grid
  // point if a neighbor solve did not converge.
  virtual absl::StatusOr<ReducedTable> BuildTable(const storage::JobInputs& inputs) = 0;
  virtual absl::StatusOr<std::shared_ptr<const TableView>> LoadTable(
      const std::string& table_json) = 0;
};

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_JOB_NUMERICS_H_
