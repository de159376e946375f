#include "server/task_loss.h"

namespace gtgen::server {

v1::TaskLossReason TaskLossReasonOf(storage::Store* store, int64_t task_id) {
  absl::StatusOr<storage::TaskRecord> task = store->GetTask(task_id);
  if (!task.ok()) return v1::TASK_LOSS_REASON_UNSPECIFIED;
  absl::StatusOr<storage::JobRecord> job = store->GetJob(task->job_id);
  if (!job.ok()) return v1::TASK_LOSS_REASON_UNSPECIFIED;
  switch (job->state) {
    case storage::JobState::kCancelled:
      return v1::TASK_LOSS_REASON_JOB_CANCELLED;
    case storage::JobState::kFailed:
      return v1::TASK_LOSS_REASON_JOB_FAILED;
    default:
      return v1::TASK_LOSS_REASON_LEASE_EXPIRED;
  }
}

}  // namespace gtgen::server
