// The coordinator's logic, independent of the transport: the job and task
// state machine over storage::Store, with the planner behind JobNumerics.
// The gRPC services (service.h) are thin wrappers that call these methods.
//
//   SubmitJob   validate (nothing stored on error) -> job QUEUED + nominal task
//   LeaseTask   oldest queued task -> LEASED until now + lease_ms; job RUNNING
//   Heartbeat   renews the leases of the tasks a worker is solving
//   CompleteTask (nominal)  stores the solution and, in the same transaction,
//               the neighbor tasks planned by core::PlanNeighborTasks
//   CompleteTask (last)     core::ReduceToGainTable -> table stored, job DONE
//   CompleteTask with lease_next  also leases the worker's next task (as
//               LeaseTask without waiting), in one round trip per task
//   LeaseTask with max_tasks  several neighbor tasks of one job in one lease
//               (at most the lease's share of the queue; see Store::LeaseTasks)
//   CompleteTasks  a batch of results (neighbor results in one transaction,
//               shared with other workers' batches arriving meanwhile: the
//               store's group commit; each with its own outcome), optionally
//               leasing the next batch. A neighbor result sent with its
//               summary (TaskResult.summary) is stored without parsing
//               result_json; the reduction checks that it fits its task.
//               A converged neighbor result is stored without its solution
//               (StoredDocument), and workers are told they may send it so.
//   FailTask / lease expiry -> back to the queue, or the job FAILS after
//               max_attempts
// Duplicate completions are ignored (accepted=false); results of tasks whose
// lease was lost are refused with FAILED_PRECONDITION, results that do not fit
// the leased task (attempt, grid index, perturbation) with INVALID_ARGUMENT.
// Worker identity: RegisterWorker issues a random secret (the store keeps its
// SHA-256, and the coordinator a copy in memory: a worker's row never
// changes); every other worker call must carry worker_id and that secret
// (PERMISSION_DENIED otherwise, NOT_FOUND for an unknown id).
// Memory: job contexts and parsed tables are cached in one LRU cache of at
// most CoordinatorOptions::cache_budget_bytes (kDefaultCacheBudgetBytes).
// Thread-safe. `store` and `numerics` must outlive the Coordinator.
#ifndef GTGEN_SERVER_COORDINATOR_H_
#define GTGEN_SERVER_COORDINATOR_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <variant>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "proto/gtgen.pb.h"
#include "server/byte_budget_cache.h"
#include "server/job_numerics.h"
#include "storage/store.h"

namespace gtgen::server {

// CompleteTasksRequest.results accepted in one call (a worker sends one
// lease's batch, at most CoordinatorOptions::max_tasks_per_lease).
inline constexpr int kMaxResultsPerCall = 256;

// Default bound on the coordinator's caches of job contexts (the aircraft
// document and nominal result sent with a job's tasks) and parsed gain tables,
// counted as their serialized bytes: 256 MiB.
inline constexpr size_t kDefaultCacheBudgetBytes = size_t{256} << 20;

// Bytes of randomness in a worker secret (sent as twice as many hex digits).
inline constexpr int kWorkerSecretBytes = 32;

struct CoordinatorOptions {
  int64_t lease_ms = 30000;           // a lease not renewed for this long expires
  int heartbeat_interval_ms = 3000;   // told to workers
  int max_attempts = 3;               // leases per task before the job fails
  int max_lease_wait_ms = 10000;      // cap on LeaseTaskRequest.wait_ms
  int max_tasks_per_lease = 32;       // cap on LeaseTaskRequest.max_tasks
  int reaper_interval_ms = 250;       // how often expired leases are looked for
  int watch_poll_ms = 500;            // WatchJob re-checks at least this often
  // WatchJob reads a job's status at most once per this interval while the job
  // runs (its tasks change it hundreds of times a second); the end of a job
  // (done, failed, cancelled) is sent at once. 0: after every change.
  int watch_min_interval_ms = 50;
  // Bound on the cached job contexts and tables together (least recently
  // used evicted first; an evicted entry is read from the store again).
  size_t cache_budget_bytes = kDefaultCacheBudgetBytes;
  // Milliseconds since the Unix epoch; tests substitute their own clock.
  std::function<int64_t()> clock;
};

class Coordinator {
 public:
  Coordinator(storage::Store* store, JobNumerics* numerics, CoordinatorOptions options);
  ~Coordinator();

  // Finishes what a previous process left: expired leases, and reductions of
  // jobs whose tasks were all done. Call once before serving.
  absl::Status Recover();
  // Background lease reaper; Stop() joins it and wakes every waiting call.
  void Start();
  void Stop();
  // Drain (a coordinator asked to stop): from now on LeaseTask (also a
  // completion's lease_next) leases nothing and answers UNAVAILABLE, while
  // results, failures, given-back leases and heartbeats are still taken.
  void BeginDrain();

  // Client-facing.
  absl::StatusOr<v1::SubmitJobResponse> SubmitJob(const v1::SubmitJobRequest& request);
  absl::StatusOr<v1::JobStatus> GetJob(const std::string& job_id);
  // Calls `send` with the current status and after changes (at most one status
  // per watch_min_interval_ms, the job's end at once) until the job is
  // terminal (OK), `send` returns false or `cancelled()` is true (CANCELLED).
  absl::Status WatchJob(const std::string& job_id,
                        const std::function<bool(const v1::JobStatus&)>& send,
                        const std::function<bool()>& cancelled);
  absl::StatusOr<v1::JobStatus> CancelJob(const std::string& job_id);
  absl::StatusOr<v1::ListJobsResponse> ListJobs(const v1::ListJobsRequest& request);
  absl::StatusOr<v1::GainPoint> QueryGains(const v1::QueryGainsRequest& request);
  absl::StatusOr<v1::ExportTableResponse> ExportTable(const v1::ExportTableRequest& request);

  // Worker-facing.
  absl::StatusOr<v1::RegisterWorkerResponse> RegisterWorker(
      const v1::RegisterWorkerRequest& request);
  absl::StatusOr<v1::LeaseTaskResponse> LeaseTask(const v1::LeaseTaskRequest& request,
                                                   const std::function<bool()>& cancelled);
  absl::StatusOr<v1::HeartbeatResponse> Heartbeat(const v1::HeartbeatRequest& request);
  absl::StatusOr<v1::CompleteTaskResponse> CompleteTask(const v1::CompleteTaskRequest& request);
  // Results in one call; neighbor results in one store transaction.
  absl::StatusOr<v1::CompleteTasksResponse> CompleteTasks(const v1::CompleteTasksRequest& request);
  absl::StatusOr<v1::FailTaskResponse> FailTask(const v1::FailTaskRequest& request);

  // One pass of the lease reaper (the background thread calls it).
  absl::Status ExpireLeases();

  struct CacheStats {
    size_t bytes = 0;      // held now, at most cache_budget_bytes
    size_t entries = 0;
    uint64_t evictions = 0;
  };
  CacheStats cache_stats();

 private:
  int64_t Now() const;
  // Wakes every waiting call; `job_may_have_ended`: also watchers that are
  // holding back a status for watch_min_interval_ms.
  void NotifyChange(bool job_may_have_ended = false);
  absl::StatusOr<v1::JobStatus> ToStatus(const storage::JobRecord& job);
  // NOT_FOUND for an unknown worker, PERMISSION_DENIED unless `secret` is the
  // one issued to it.
  absl::Status CheckWorker(const std::string& worker_id, const std::string& secret);
  // The SHA-256 (hex) of the secret issued to `worker_id` ("" for a worker
  // registered without one), from memory or, the first time, the store;
  // nullopt for an unknown worker.
  absl::StatusOr<std::optional<std::string>> WorkerSecretSha256(const std::string& worker_id);
  // The checks of a neighbor result sent with its summary, made inside the
  // store's transaction on the task as stored (CompleteTasks' check): it must
  // be a plain neighbor task (not one that plans tasks), with the attempt of
  // a lease, a result within its size limit and the summary's labels; fills
  // `solution` from the summary and result_json (StoredDocument). Calls no Store
  // method.
  absl::Status CheckSummarizedResult(const storage::TaskRecord& task, const v1::TaskResult& result,
                                     storage::SolutionRecord* solution) const;
  // The document stored for a result of `task`: a converged plain neighbor
  // result's without its solution (core::ConvergedNeighborRecord: nothing
  // reads a converged result's nodes, and they were most of each
  // completion's bytes written); any other as received (a failed result's
  // nodes are its diagnostics; a nominal's and a heading chain's plan tasks).
  std::string StoredDocument(const storage::TaskRecord& task, bool converged,
                             const std::string& result_json) const;
  absl::StatusOr<v1::JobContext> Context(int64_t job_id, bool need_nominal);
  // Leased `tasks` that the worker will not receive (`why`) back to the
  // queue, as if it had given them back unsolved; a failure is logged (the
  // lease then expires).
  void GiveBack(const std::string& worker_id, const std::vector<storage::TaskRecord>& tasks,
                const std::string& why);
  // The checks of a LeaseTaskRequest's own fields (wait_ms, max_tasks,
  // cached_job_ids); INVALID_ARGUMENT naming the field.
  absl::Status CheckLeaseRequest(const v1::LeaseTaskRequest& request) const;
  // UNAVAILABLE while stopping or draining (no new leases), else OK.
  absl::Status LeaseUnavailable();
  // request.max_tasks clamped to [1, CoordinatorOptions::max_tasks_per_lease].
  int LeaseMaxTasks(const v1::LeaseTaskRequest& request) const;
  // The response for leased `tasks` (one job's): the first carries the job's
  // context unless the worker has it (request.cached_job_ids).
  absl::StatusOr<v1::LeaseTaskResponse> LeaseResponse(const std::vector<storage::TaskRecord>& tasks,
                                                      const v1::LeaseTaskRequest& request);
  // LeaseTask without waiting for `worker_id` (a completion's lease_next); a
  // failure is logged, naming `with`, and leases nothing.
  v1::LeaseTaskResponse LeaseNext(const v1::LeaseTaskRequest& lease_next,
                                  const std::string& worker_id, const std::string& secret,
                                  const std::string& with);
  // Reduces a job whose tasks are all done: stores the table or fails the job.
  absl::Status ReduceJob(int64_t job_id);
  absl::StatusOr<std::shared_ptr<const TableView>> Table(int64_t job_id);

  storage::Store* store_;
  JobNumerics* numerics_;
  CoordinatorOptions options_;

  std::mutex mu_;
  std::condition_variable changed_;  // waited on with mu_ held
  uint64_t generation_ ABSL_GUARDED_BY(mu_) = 0;  // bumped on every state change
  // Bumped when a job may have ended (NotifyChange(true)).
  uint64_t ended_ ABSL_GUARDED_BY(mu_) = 0;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::atomic<bool> draining_{false};  // BeginDrain()
  std::set<int64_t> reducing_ ABSL_GUARDED_BY(mu_);
  // Worker id -> SHA-256 of its secret, as stored (the store's rows never
  // change once registered; one coordinator per database).
  std::mutex secrets_mu_;
  std::map<std::string, std::string> secret_sha256_ ABSL_GUARDED_BY(secrets_mu_);
  // Job contexts (with nominal results) and parsed tables, by job id.
  enum class CacheKind { kContext, kTable };
  using CacheValue =
      std::variant<std::shared_ptr<const v1::JobContext>, std::shared_ptr<const TableView>>;
  ByteBudgetCache<std::pair<CacheKind, int64_t>, CacheValue> cache_ ABSL_GUARDED_BY(mu_);
  // Started by Start() with mu_ held; joined by Stop() without it (the thread
  // itself takes mu_).
  std::thread reaper_;
};

// "17" -> 17; NOT_FOUND "job 'x' not found" for anything that is not a job id.
absl::StatusOr<int64_t> ParseJobId(const std::string& job_id);

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_COORDINATOR_H_
