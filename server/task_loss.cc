#include "server/task_loss.h"

namespace gtgen::server {

v1::TaskLossReason TaskLossReasonOf(storage::Store* store, int64_t task_id) {
  absl::StatusOr<storage::TaskRecord> task = store->GetTask(task_id);
  if (!task.ok()) return v1::TASK_LOSS_REASON_UNSPECIFIED;
  // The state alone: a heartbeat asks for every task it lists that was
  // completed while it was on its way, and GetJob counts the job's tasks.
  absl::StatusOr<storage::JobState> state = store->GetJobState(task->job_id);
  if (!state.ok()) return v1::TASK_LOSS_REASON_UNSPECIFIED;
  switch (*state) {
    case storage::JobState::kCancelled:
      return v1::TASK_LOSS_REASON_JOB_CANCELLED;
    case storage::JobState::kFailed:
      return v1::TASK_LOSS_REASON_JOB_FAILED;
    default:
      return v1::TASK_LOSS_REASON_LEASE_EXPIRED;
  }
}

}  // namespace gtgen::server
