// The worker loop: registers with the coordinator, then `threads` loops each
// lease a task or a batch of neighbor tasks (long-poll), solve them in turn
// with a TaskSolver and report them: a batch's results together
// (CompleteTasks, which also leases the next batch), a nominal result alone
// (CompleteTask), a failure at once (FailTask). One heartbeat thread renews
// the leases of the tasks held and drops those the coordinator says are lost
// (cancelled job, expired lease): a lost task still waiting in its batch is
// skipped, and one being solved is cancelled (its core::Cancellation is set;
// the numerics stop at their next check, within a second) and logged with
// the coordinator's reason (job cancelled, job FAILED, lease expired:
// HeartbeatResponse.lost_tasks), not as a failure. Calls follow proto/transport.h's policies: registration and
// leases are retried (backoff 0.1 s .. 3 s) until they succeed or Stop();
// a finished result is reported through a coordinator outage of at least 60 s
// and at least twice the lease (kWorkerReportPolicy: wait-for-ready,
// UNAVAILABLE, ABORTED and DEADLINE_EXCEEDED retried; the coordinator renews
// the leases it finds when it restarts, so the outage costs no attempt); NOT_FOUND for the worker id (a coordinator with
// a new database) re-registers, and so does PERMISSION_DENIED for its secret
// (a new database where another worker has this id), once: refused again
// before any call succeeded, the worker stops. Refused credentials stop it:
// UNAUTHENTICATED (the token) on any call makes Run() return that error (and
// gtgen-worker exit 1) instead of retrying. Every call after registration
// carries the worker id and the secret RegisterWorker returned. `channel` should come from
// proto::MakeClientChannel (gRPC's retry policy, message limits). Thread-safe:
// Stop() may be called from any thread. `solver` must outlive the Worker.
#ifndef GTGEN_WORKER_WORKER_H_
#define GTGEN_WORKER_WORKER_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "core/cancellation.h"
#include "proto/gtgen.grpc.pb.h"
#include "proto/transport.h"
#include "worker/solver.h"

namespace gtgen::worker {

struct WorkerOptions {
  int threads = 1;            // tasks solved at once
  int lease_wait_ms = 2000;   // long-poll of LeaseTask
  std::string hostname;       // reported to the coordinator; default: gethostname()
  bool verbose = true;        // one log line per task on stderr
  // Each completion also leases the next task (CompleteTaskRequest.lease_next):
  // one round trip per task instead of two.
  bool lease_with_completion = true;
  // Neighbor tasks leased at once (LeaseTaskRequest.max_tasks) and their
  // results sent together (CompleteTasks) when the batch is solved; the
  // coordinator gives fewer near the end of a job's queue. 1: one at a time.
  int max_tasks_per_lease = 16;
  // Once Stop() is called, tasks leased but not started are given back to
  // the queue at once by the heartbeat thread (FailTaskRequest.released: not
  // counted as an attempt) instead of being solved first; running solves are
  // finished and reported. gtgen-worker sets it.
  bool release_on_stop = false;
  // > 0: the worker stops by itself (Run() returns OK) once a lease has found
  // no task and none was leased for this long [ms] (a Slurm job array's
  // workers end when the queue is empty). 0: never.
  int idle_exit_ms = 0;
};

class Worker {
 public:
  Worker(std::shared_ptr<grpc::Channel> channel, TaskSolver* solver, WorkerOptions options);
  ~Worker();

  // Registers, then serves until Stop(). Returns OK after Stop(), or the error
  // that made registration impossible (other than UNAVAILABLE, which is
  // retried), or the refusal of this worker's credentials (UNAUTHENTICATED,
  // PERMISSION_DENIED) that stopped it.
  absl::Status Run();
  // Asks Run() to return: stops leasing and cancels pending long-polls; the
  // tasks already leased (one batch at most per thread) are solved and
  // reported first (with release_on_stop only the running ones; the others
  // are given back), each report with the attempt in flight only (up to 30 s
  // against an unreachable coordinator; no retry starts after Stop()).
  void Stop();
  // Gives back every task leased and not yet reported (FailTask with
  // released: requeued at once, not counted as an attempt), one attempt each
  // of at most 5 s; returns how many the coordinator took back. For a
  // stopping process whose grace period ran out while solves were still
  // running (their results would be refused afterwards: lease lost).
  int ReleaseActive(const std::string& why);

  std::string worker_id() const;
  int tasks_completed() const { return tasks_completed_.load(); }
  int tasks_failed() const { return tasks_failed_.load(); }
  // Solves stopped because their task was lost (job cancelled, lease gone).
  int tasks_cancelled() const { return tasks_cancelled_.load(); }

 private:
  absl::Status Register();
  void SolveLoop(int thread_index);
  void HeartbeatLoop();
  // FailTask(released) of `task` (its id and attempt), one attempt; false if
  // the coordinator did not take it (or it was lost already).
  bool Release(const v1::Task& task, const std::string& why);
  bool Stopping() const;
  std::string WorkerSecret() const;
  // kWorkerReportPolicy, retried for at least twice the coordinator's lease.
  proto::CallPolicy ReportPolicy() const;
  // A call's refusal of this worker's credentials: UNAUTHENTICATED stops the
  // worker (Run() returns it); PERMISSION_DENIED (the secret) asks for a new
  // registration once (true: register again), and stops it when it comes
  // again before a call has succeeded. False for any other status.
  bool CredentialsRefused(const grpc::Status& s, const std::string& call);
  // Stops the worker; Run() returns `error`.
  void Fail(const absl::Status& error);
  // Sleeps `ms` or until Stop(); false if stopping.
  bool SleepUnlessStopping(std::chrono::milliseconds ms);
  // The sleep of proto::CallWithRetry for this worker: the first retry of
  // `what` is logged; a retry waits out its backoff unless Stop() is called.
  proto::RetrySleep Retrying(std::string what);
  // Reports the task's result (CompleteTask, or FailTask for an error or a
  // result the coordinator refused as unreadable); returns the next tasks if
  // they were leased with the completion.
  std::vector<v1::Task> Report(const v1::Task& task, const absl::StatusOr<std::string>& result,
                               double wall_s, bool lease_next);
  // A completion (CompleteTask or CompleteTasks: `method`) of `request`
  // under proto::kWorkerReportPolicy, logged as `what` when retried;
  // `lease_next`: the next tasks are asked for with it (not once stopping).
  template <typename Request, typename Response>
  grpc::Status SendCompletion(
      grpc::Status (v1::WorkerService::Stub::*method)(grpc::ClientContext*, const Request&,
                                                      Response*),
      const std::string& what, bool lease_next, Request* request, Response* response);
  // FailTask for `task`; returns no tasks.
  std::vector<v1::Task> ReportFailure(const v1::Task& task, const absl::Status& error,
                                      double wall_s, const std::string& worker_id);
  // A solved neighbor result waiting to be sent with its batch.
  struct Finished {
    v1::Task task;
    std::string result_json;
    double wall_s = 0.0;
  };
  // Sends `finished` in one CompleteTasks call (results refused as unreadable
  // are reported as failures); returns the tasks leased with it.
  std::vector<v1::Task> ReportBatch(std::vector<Finished> finished, bool lease_next);
  // LeaseTaskRequest fields for this worker (cached contexts, max_tasks).
  void FillLeaseRequest(v1::LeaseTaskRequest* request);
  std::vector<std::string> CachedJobIds();
  // Takes `task_id` out of lost_: why it was lost, or nullopt if it was not.
  std::optional<v1::TaskLossReason> TakeLostLocked(int64_t task_id) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void CacheContext(const v1::JobContext& context);

  std::unique_ptr<v1::WorkerService::Stub> stub_;
  TaskSolver* solver_;
  WorkerOptions options_;

  mutable std::mutex mu_;
  std::condition_variable stop_cv_;  // waited on with mu_ held; notified by Stop()
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::string worker_id_ ABSL_GUARDED_BY(mu_);
  std::string worker_secret_ ABSL_GUARDED_BY(mu_);  // RegisterWorkerResponse.worker_secret
  // A call has succeeded since the last registration (PERMISSION_DENIED then
  // means a new coordinator database, not a bad secret of our own).
  bool identity_confirmed_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status failure_ ABSL_GUARDED_BY(mu_);  // what stopped the worker, returned by Run()
  int heartbeat_interval_ms_ ABSL_GUARDED_BY(mu_) = 3000;
  int64_t lease_duration_ms_ ABSL_GUARDED_BY(mu_) = 0;  // RegisterWorkerResponse.lease_duration_ms
  // Tasks leased and not yet reported: id -> attempt.
  std::map<int64_t, int32_t> active_ ABSL_GUARDED_BY(mu_);
  // Of active_, those not started yet (in a solve loop's queue): id -> attempt.
  std::map<int64_t, int32_t> waiting_ ABSL_GUARDED_BY(mu_);
  // Taken out of a queue to be given back (release_on_stop); the solve loop
  // skips them.
  std::set<int64_t> given_back_ ABSL_GUARDED_BY(mu_);
  // When a task was last leased (or Run() began), for idle_exit_ms.
  std::atomic<std::chrono::steady_clock::time_point> last_work_{};
  // Of those, lost per the coordinator, with why (HeartbeatResponse.lost_tasks).
  std::map<int64_t, v1::TaskLossReason> lost_ ABSL_GUARDED_BY(mu_);
  // The cancellation flags of the tasks being solved now (one per solving
  // thread, in scope around TaskSolver::Solve): the heartbeat sets a task's
  // flag when the coordinator says it is lost, and the solve stops at its
  // next check (core/cancellation.h).
  std::map<int64_t, core::Cancellation*> solving_ ABSL_GUARDED_BY(mu_);
  std::atomic<int> tasks_cancelled_{0};
  // Job id -> context with nominal, at most kMaxCachedContexts, oldest first
  // in context_order_.
  std::map<std::string, v1::JobContext> contexts_ ABSL_GUARDED_BY(mu_);
  std::deque<std::string> context_order_ ABSL_GUARDED_BY(mu_);
  // In-flight long-polls, cancelled by Stop().
  std::set<grpc::ClientContext*> pending_ ABSL_GUARDED_BY(mu_);
  std::atomic<int> tasks_completed_{0};
  std::atomic<int> tasks_failed_{0};
  std::atomic<bool> no_complete_tasks_rpc_{false};  // the coordinator answered UNIMPLEMENTED
  // RegisterWorkerResponse.converged_results_without_solution: a converged
  // neighbor result sent with its summary goes without its solution.
  std::atomic<bool> send_converged_without_solution_{false};
};

// gtgen-worker --coordinator HOST:PORT [--threads N]: serves until SIGINT or
// SIGTERM. Returns the process exit code.
int WorkerMain(int argc, char** argv);

}  // namespace gtgen::worker

#endif  // GTGEN_WORKER_WORKER_H_
