// Why a task is no longer leased to the worker that asks about it (issue 20:
// a worker logs a cancelled job's task as cancelled, not as a fault).
// Thread-safe as the store is.
#ifndef GTGEN_SERVER_TASK_LOSS_H_
#define GTGEN_SERVER_TASK_LOSS_H_

#include <cstdint>

#include "proto/gtgen.pb.h"
#include "storage/store.h"

namespace gtgen::server {

// The reason for a task the store says is not leased to the asking worker
// (RenewLeases returned it, or a completion was refused FAILED_PRECONDITION):
// its job CANCELLED or FAILED, else its lease expired and it was requeued (it
// may have been leased to another worker, or solved, since). UNSPECIFIED for
// an unknown task or a store error. Reads only; `store` must not be null.
v1::TaskLossReason TaskLossReasonOf(storage::Store* store, int64_t task_id);

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_TASK_LOSS_H_
